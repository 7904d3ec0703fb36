"""Training callbacks: reward terms to TensorBoard, a tqdm progress bar, and keeping the
observation-normalisation statistics next to the best model."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback


class RewardTermsCallback(BaseCallback):
    """Logs the mean per step of every ``reward_*`` term the env puts in ``info``, and of
    the task's other numeric diagnostics named in ``extra``, once per rollout."""

    def __init__(self, extra: tuple[str, ...] = ("distance", "spilled", "tilt")):
        super().__init__()
        self.extra = extra
        self._sums: dict[str, float] = defaultdict(float)
        self._counts: dict[str, int] = defaultdict(int)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            for k, v in info.items():
                if (k.startswith("reward_") or k in self.extra) and isinstance(
                        v, (int, float, np.floating)) and not isinstance(v, bool):
                    self._sums[k] += float(v)
                    self._counts[k] += 1
        return True

    def _on_rollout_end(self) -> None:
        for k, s in self._sums.items():
            name = "reward_terms" if k.startswith("reward_") else "task"
            self.logger.record(f"{name}/{k}", s / max(self._counts[k], 1))
        self._sums.clear()
        self._counts.clear()


class TqdmCallback(BaseCallback):
    """A progress bar over the training's env steps (tqdm, no extra dependency)."""

    def __init__(self, total: int):
        super().__init__()
        self.total = total
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, unit="step",
                        dynamic_ncols=True, smoothing=0.05)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


class SaveNormalizationCallback(BaseCallback):
    """With ``EvalCallback(callback_on_new_best=...)``: writes the training env's
    VecNormalize statistics next to ``best_model.zip``, so the two always match."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            vn.save(str(self.path))
        return True
