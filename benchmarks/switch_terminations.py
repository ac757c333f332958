"""When do episodes end after a policy transition? A histogram of control steps since the last switch.

Rolls a run's experts (stochastic actions, as in training, or ``--deterministic`` means; the snapshot's
or those of ``--iteration``) in the training env that the run's own config builds, optionally with
another ``rpg.switch_grace``, and counts every termination by how many control steps had passed since
the world's last transition (worlds that had not switched since reset are counted apart). A termination at
step 1 is a transition its expert never got to act on.

    .venv/bin/python benchmarks/switch_terminations.py --run runs/rpg --steps 500 [--grace 0.5]

Prints the histogram; phase 8 (runs/rpg at 708) is in docs/training.md, "Transitions: a grace window".
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import shutil
import tempfile
from pathlib import Path

import torch
import yaml

REPO = Path(__file__).resolve().parents[1]
EDGES = (2, 3, 5, 10, 25, 50, 100, 1 << 31)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", default=str(REPO / "runs/rpg"))
    ap.add_argument("--motions", default=str(REPO / "datasets/manifests/rpg_fight_clean.yaml"))
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--grace", type=float, default=None, help="rpg.switch_grace [s] (default: the run's)")
    ap.add_argument("--iteration", type=int, default=None,
                    help="roll the experts of experts/<skill>/model_<it>.pt instead of the snapshot's")
    ap.add_argument("--deterministic", action="store_true", help="the action means (as the evaluator plays them)")
    args = ap.parse_args()
    from rpgkit.motionlib import MotionLib
    from rpgkit.train import TrainConfig
    from rpgkit.train.env import TrackingEnv, training_library
    from rpgkit.train.runner import MultiExpertRunner

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:  # resume() reads the run; a copy keeps it untouched
        run = Path(tmp) / "run"
        shutil.copytree(args.run, run, ignore=shutil.ignore_patterns("model_*.pt", "tb"))
        cfg = TrainConfig.from_dict(yaml.safe_load((run / "config.yaml").read_text())["config"], str(run))
        if args.grace is not None:
            cfg = cfg.replace(rpg=dataclasses.replace(cfg.rpg, switch_grace=args.grace))
        lib = training_library(MotionLib.load(args.motions, robot=cfg.robot, device=cfg.device), cfg)
        env = TrackingEnv(lib, cfg.replace(iterations=1))
        runner = MultiExpertRunner(env, cfg, run, log=False)
        runner.resume()
        if args.iteration is not None:
            from rpgkit.errors import RpgkitError
            from rpgkit.policy.checkpoint import load_expert_checkpoint

            for m, skill in enumerate(runner.skills):
                path = Path(args.run) / "experts" / skill / f"model_{args.iteration}.pt"
                ck = load_expert_checkpoint(path)  # one clear error for a missing file or field
                if ck["skill"] != skill:
                    raise RpgkitError(f"{path}: field 'skill' is {ck['skill']!r}, expected {skill!r}")
                runner.algs[m].actor.load_state_dict(ck["actor_state_dict"], strict=True)
        N = env.num_envs
        hist: collections.Counter[int] = collections.Counter()
        switches = unswitched = 0
        obs = env.get_observations()
        for _ in range(args.steps):
            # the env's own counter, as its terminations see it (step() adds 1 first; a reset clears it)
            since = env.since_switch + 1
            obs, _, _, extras = env.step(runner.act(obs, env.skill, stochastic=not args.deterministic)[0])
            term, sw = extras["terminated"], extras["switched"]
            switched_before = since < env.since_switch.new_tensor(1 << 30)
            hist.update(since[term & switched_before].tolist())
            unswitched += int((term & ~switched_before).sum())
            switches += int(sw.sum())
        env.close()
    after = sum(hist.values())
    which = f"model_{args.iteration}" if args.iteration is not None else "snapshot"
    mode = "deterministic" if args.deterministic else "stochastic"
    print(f"{args.run} ({which}, {mode}): {N} worlds x {args.steps} steps, switch_grace {cfg.rpg.switch_grace} s, "
          f"{switches} transitions, {after} terminations after one ({after / max(switches, 1):.2f} per "
          f"transition), {unswitched} without one")
    lo = 1
    for hi in EDGES:
        c = sum(v for k, v in hist.items() if lo <= k < hi)
        print(f"  {lo:>4}-{min(hi - 1, 9999):>4} steps after the switch: {c:5d} ({c / max(after, 1):.2f})")
        lo = hi


if __name__ == "__main__":
    main()
