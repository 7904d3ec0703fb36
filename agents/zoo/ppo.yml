# Hyper-parameters for rl-baselines3-zoo (https://github.com/DLR-RM/rl-baselines3-zoo),
# the same as agents/configs/*.toml where the zoo can express them:
#   python -m rl_zoo3.train --algo ppo --env SphGym/FloatUpright-v0 --gym-packages envs \
#       --conf-file agents/zoo/ppo.yml --vec-env subproc
# The zoo's default extractor for a Dict space (SB3's CombinedExtractor) reads the flat
# density grid with an MLP; train.py's CNN needs its grid shape, which the zoo cannot pass.
SphGym/FloatUpright-v0: &defaults
  policy: MultiInputPolicy
  n_timesteps: !!float 1.5e5
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': True, 'norm_obs_keys': ['body']}"
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-0.5)"

SphGym/FloatToTarget-v0:
  <<: *defaults

SphGym/CarryCup-v0:
  <<: *defaults
