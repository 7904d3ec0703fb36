"""A robustness sweep, not a timing: random scenes with one or two dynamic bodies much
lighter than the fluid (sph_gym.validation_coupling.light_body_scenes), each run for 1 s;
prints what stopped each scene that did not run to the end, and the count.

    python benchmarks/light_bodies.py [--seed 2] [--scenes 80] [--t-end 1.0]

docs/validation.md, "Light bodies: their share in the DFSPH factor", gives the counts for
seeds 1 to 3 before and after that change.
"""

from __future__ import annotations

import argparse

from sph_gym.validation_coupling import light_body_sweep


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--scenes", type=int, default=80, help="scenes drawn (overlapping "
                    "bodies are left out, so fewer run)")
    ap.add_argument("--t-end", type=float, default=1.0, help="simulated seconds per scene")
    args = ap.parse_args(argv)
    if args.scenes < 1 or not args.t_end > 0.0:
        ap.error("--scenes must be at least 1 and --t-end positive")
    runs = light_body_sweep(args.seed, args.scenes, args.t_end)
    failed = [r for r in runs if r.error]
    print("| scene | spacing, m | bodies (shape, density ratio) | stopped by |")
    print("|---|---|---|---|")
    for r in failed:
        print(f"| {r.index} | {r.spacing} | {r.bodies} | {r.error[:120]} |")
    unresolved = sum(r.unresolved for r in runs)
    print(f"\nseed {args.seed}: {len(failed)} of {len(runs)} scenes stopped; {unresolved} had a "
          "body lighter than half a fluid particle, which the coupling does not resolve "
          "(sph_gym.UnresolvedBodyWarning)")
    print(f"reproduce: python benchmarks/light_bodies.py --seed {args.seed} "
          f"--scenes {args.scenes} --t-end {args.t_end}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
