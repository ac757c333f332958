"""Training throughput against the physics-only limit, measured in the same run on the same model.

For each configuration below, one process builds the real training env (``TrackingEnv`` on the four
fighting clips, RPG on, domain randomization on, 256 worlds, decimation 4) and measures

* the **physics limit**: ``MujocoCpuSim.step`` (one ``mujoco.rollout`` call) on that env's own worlds, in
  the states training visits, with the configuration's physics threads (2 = both cores), nothing else;
* **training**: real ``MultiExpertRunner`` iterations (``rpgkit train experts``) and, last, real
  ``GatingRunner`` iterations (``rpgkit train gating`` over the committed ``runs/rpg_fight_stand`` experts);

and prints env-steps/s (median over the timed iterations), the ratio to the limit and where an
iteration's wall time goes (physics, policy inference, rewards/terminations, resets, reference and
observations, the PPO update; with ``overlap`` collection and update run at once, so the phases add
up to more than the wall time).

Machine load: the CPU time that *other* processes used during each measurement is read from /proc;
a figure measured while others held more than 0.15 cores is marked ``CONTENDED`` and should be rerun.

    .venv/bin/python benchmarks/train_throughput.py [--iterations 8] [--worlds 256] [--only NAME,...]

Writes benchmarks/results/train_throughput.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MANIFEST = REPO / "datasets/manifests/rpg_fight.yaml"
GATE_EXPERTS = REPO / "runs/rpg_fight_stand"
PAPER_NETS = (512, 256, 128)

# name -> (TrainConfig.ppo overrides, physics threads)
CONFIGS: dict[str, tuple[dict, int]] = {
    "before (serial, Adam foreach)": (dict(fused_adam=False), 2),
    "fused Adam": (dict(fused_adam=True), 2),
    "bf16 autocast": (dict(fused_adam=True, mixed_precision=True), 2),
    "overlap, physics 1 thread": (dict(fused_adam=True, overlap=True), 1),
    "overlap, physics 2 threads": (dict(fused_adam=True, overlap=True), 2),
    # the runs/rpg phase-3 batch (docs/training.md): 96 control steps per world per update
    "overlap, 96 steps per world": (dict(fused_adam=True, overlap=True, num_steps_per_env=96), 1),
    # both speed-ups together (bf16 keeps the heads in float32: rpgkit.train.precision)
    "overlap + bf16, physics 1 thread": (dict(fused_adam=True, overlap=True, mixed_precision=True), 1),
    "overlap + bf16, 96 steps per world": (
        dict(fused_adam=True, overlap=True, mixed_precision=True, num_steps_per_env=96), 1),
    # a cheaper float32 update (issue 15, item 2): fewer passes, or fewer and larger mini-batches; these
    # are learning choices, to be kept only if learning per wall-clock second at equal env steps holds
    "overlap, 96 steps, 3 epochs": (
        dict(fused_adam=True, overlap=True, num_steps_per_env=96, num_learning_epochs=3), 1),
    "overlap, 96 steps, 2 mini-batches": (
        dict(fused_adam=True, overlap=True, num_steps_per_env=96, num_mini_batches=2), 1),
}

# name -> (GatingConfig.ppo overrides, physics threads); fused Adam is the gate's default
GATING_CONFIGS: dict[str, tuple[dict, int]] = {
    "gating (train gating, 4 frozen experts)": ({}, 2),
    "gating, overlap": ({"overlap": True}, 2),
    # the update is matmul-bound (5 epochs of the 719-input gate, twice per sample for the smoothness
    # loss, and a 512-256-128 critic): bf16 halves it, so overlap can hide it behind the collection
    "gating, overlap + bf16": ({"overlap": True, "mixed_precision": True}, 2),
    "gating, overlap + bf16, physics 1 thread": ({"overlap": True, "mixed_precision": True}, 1),
}


# ---------------------------------------------------------------------------- machine load
def _cpu_seconds_of_others(own: set[int]) -> float:
    """CPU seconds (user + system) all processes but ours have used so far."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) in own:
            continue
        try:
            fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])  # utime, stime (children not yet reaped are excluded)
    return total / tick


class LoadProbe:
    """Cores used by other processes while a block runs (``with LoadProbe() as p: ...; p.others``)."""

    def __enter__(self):
        self._own = {os.getpid()}
        self._c0, self._t0 = _cpu_seconds_of_others(self._own), time.perf_counter()
        return self

    def __exit__(self, *exc):
        dt = time.perf_counter() - self._t0
        self.others = max(0.0, (_cpu_seconds_of_others(self._own) - self._c0) / dt)
        self.loadavg = os.getloadavg()[0]


# ---------------------------------------------------------------------------- measurements
def build_config(ppo: dict, threads: int, worlds: int):
    from rpgkit.train.config import TrainConfig

    cfg = TrainConfig(num_envs=worlds, torch_threads=1, save_interval=10**6)
    return cfg.replace(
        env=dataclasses.replace(cfg.env, num_threads=threads),
        ppo=dataclasses.replace(cfg.ppo, actor_hidden_dims=PAPER_NETS, critic_hidden_dims=PAPER_NETS, **ppo),
    )


def physics_limit(env, steps: int) -> float:
    """Env-steps/s of the env's own sim stepping its current worlds (targets: the last actions' targets)."""
    import numpy as np

    sim = env.sim
    targets = np.asarray(sim._last_targets).copy()
    saved = sim.state.copy(), sim.sensordata.copy()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(targets)
    rate = sim.num_worlds * steps / (time.perf_counter() - t0)
    sim.state[:], sim.sensordata[:] = saved  # leave the worlds where training had them
    return rate


def measure_experts(name: str, ppo: dict, threads: int, worlds: int, iterations: int, lib) -> dict:
    import torch

    from rpgkit.train.env import TrackingEnv
    from rpgkit.train.runner import MultiExpertRunner

    cfg = build_config(ppo, threads, worlds)
    env = TrackingEnv(lib, cfg)
    with tempfile.TemporaryDirectory() as tmp:
        runner = MultiExpertRunner(env, cfg, tmp, log=False)
        runner.learn(2)  # warm-up: allocations, first updates, the states training visits
        with LoadProbe() as lp_limit:
            limit = physics_limit(env, 30)
        with LoadProbe() as lp:
            runner.learn(iterations)
        phases = runner.timings[-iterations:]
        rates = [p["env_steps"] / p["wall_s"] for p in phases]
    env.close()
    del runner
    torch.set_num_threads(1)
    med = statistics.median(rates)
    return {
        "name": name,
        "ppo": ppo,
        "physics_threads": threads,
        "physics_limit": limit,
        "env_steps_per_s": med,
        "ratio": med / limit,
        "iterations": iterations,
        "phases_s_per_iteration": _median_phases(phases),
        "others_cores": max(lp.others, lp_limit.others),
        "loadavg": lp.loadavg,
        "contended": max(lp.others, lp_limit.others) > 0.15,
    }


def _median_phases(rows: list[dict]) -> dict:
    keys = sorted({k for r in rows for k in r if isinstance(r.get(k), float) and k != "env_steps"})
    return {k: statistics.median(r.get(k, 0.0) for r in rows) for k in keys}


def measure_gating(name: str, ppo: dict, worlds: int, iterations: int, threads: int) -> dict:
    """Real ``GatingRunner`` iterations over the committed experts (``ppo``: GatingConfig.ppo overrides)."""
    from rpgkit.train.gating_runner import GatingConfig, GatingRunner, build_gating_env

    d = {"num_envs": worlds, "save_interval": 10**6, "physics_threads": threads, **({"ppo": ppo} if ppo else {})}
    cfg = GatingConfig.from_dict(d)
    env, policy, cks, motions = build_gating_env(GATE_EXPERTS, cfg)[:4]
    with tempfile.TemporaryDirectory() as tmp:
        runner = GatingRunner(env, policy, cfg, tmp, cks, motions, log=False)
        runner.learn(2)
        with LoadProbe() as lp_limit:
            limit = physics_limit(env, 30)
        with LoadProbe() as lp:
            t0, s0 = time.perf_counter(), runner.env_steps
            runner.learn(iterations)
            total = (runner.env_steps - s0) / (time.perf_counter() - t0)
        phases = getattr(runner, "timings", [])[-iterations:]  # the former gating runner kept no timings
    env.close()
    rates = [p["env_steps"] / p["wall_s"] for p in phases] or [total]
    med = statistics.median(rates)
    return {
        "name": name,
        "ppo": ppo,
        "physics_limit": limit,
        "env_steps_per_s": med,
        "ratio": med / limit,
        "iterations": iterations,
        "phases_s_per_iteration": _median_phases(phases) if phases else {},
        "others_cores": max(lp.others, lp_limit.others),
        "loadavg": lp.loadavg,
        "contended": max(lp.others, lp_limit.others) > 0.15,
        "physics_threads": threads,
        "worlds": worlds,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--iterations", type=int, default=6)
    ap.add_argument("--worlds", type=int, default=256)
    ap.add_argument("--gate-worlds", type=int, default=128)
    ap.add_argument("--only", default="", help="comma-separated config names (substring match), 'gating'")
    ap.add_argument("--out", default=str(REPO / "benchmarks/results/train_throughput.json"))
    args = ap.parse_args()
    os.environ.setdefault("RPGKIT_DATA", str(REPO.parent / "shared/data"))

    from rpgkit.motionlib import MotionLib
    from rpgkit.motionlib.ground import grounded_library

    lib = grounded_library(MotionLib.load(MANIFEST))
    picks = [s for s in args.only.split(",") if s]
    results = []
    for name, (ppo, threads) in CONFIGS.items():
        if picks and not any(p in name for p in picks):
            continue
        r = measure_experts(name, ppo, threads, args.worlds, args.iterations, lib)
        results.append(r)
        _print(r)
    for name, (ppo, threads) in GATING_CONFIGS.items():
        if picks and not any(p in name for p in picks):
            continue
        r = measure_gating(name, ppo, args.gate_worlds, args.iterations, threads)
        results.append(r)
        _print(r)
    base = next((r for r in results if r["name"].startswith("before")), None)
    if base:
        for r in results:
            r["speedup_vs_before"] = r["env_steps_per_s"] / base["env_steps_per_s"]
    if picks and Path(args.out).is_file():  # a partial run updates its entries, keeps the others
        old = json.loads(Path(args.out).read_text()).get("results", [])
        mine = {r["name"] for r in results}
        results = [r for r in old if r["name"] not in mine] + results
    out = {
        "worlds": args.worlds,
        "networks": list(PAPER_NETS),
        "cpu_count": os.cpu_count(),
        "uptime_loadavg": os.getloadavg(),
        "results": results,
    }
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")
    return 0


def _print(r: dict) -> None:
    flag = ""
    if r["contended"]:
        flag = f"  CONTENDED (others used {r['others_cores']:.2f} cores): rerun on a quiet machine"
    print(f"{r['name']:<34} {r['env_steps_per_s']:8.0f} env-steps/s  limit {r['physics_limit']:8.0f}  "
          f"ratio {r['ratio']:.2f}  (physics threads {r['physics_threads']}, load {r['loadavg']:.2f}){flag}")
    ph = r.get("phases_s_per_iteration")
    if ph:
        print("    per iteration [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in ph.items()))
    sys.stdout.flush()


if __name__ == "__main__":
    raise SystemExit(main())
