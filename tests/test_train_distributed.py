"""Data-parallel expert training (rpgkit.train.distributed): torchrun variables, and real 2-rank runs on
the CPU with the gloo backend (rsl-rl-lib's PPO averages the updates; rank 0 writes the run)."""

from __future__ import annotations

import csv
import dataclasses
import os
import socket
import subprocess
import sys

import pytest
import torch
from _train_helpers import SAMPLE, tiny_cfg

from rpgkit.errors import RpgkitError
from rpgkit.train.distributed import DistContext

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_context_reads_the_torchrun_variables():
    assert DistContext.from_env({}) == DistContext(1, 0, 0)
    ctx = DistContext.from_env({"WORLD_SIZE": "4", "RANK": "3", "LOCAL_RANK": "1"})
    assert (ctx.enabled, ctx.is_main, ctx.device("cuda"), ctx.device("cpu")) == (True, False, "cuda:1", "cpu")
    assert ctx.backend("cuda:1") == "nccl" and ctx.backend("cpu") == "gloo"
    assert ctx.multi_gpu_cfg() == {"global_rank": 3, "local_rank": 1, "world_size": 4}
    assert DistContext().multi_gpu_cfg() is None
    with pytest.raises(RpgkitError, match="RANK=2"):
        DistContext.from_env({"WORLD_SIZE": "2", "RANK": "2"})


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rank(rank: int, world: int, port: int, out: str, overlap: bool) -> None:
    """One rank of a 2-process run (started by torch.multiprocessing with the torchrun variables)."""
    os.environ.update(
        MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE=str(world), RANK=str(rank), LOCAL_RANK=str(rank)
    )
    from rpgkit.train.runner import train_experts

    cfg = tiny_cfg().replace(iterations=2)
    cfg = cfg.replace(ppo=dataclasses.replace(cfg.ppo, overlap=overlap))
    runner = train_experts(SAMPLE, os.path.join(out, "run"), cfg, log=False)
    alg = runner.algs[0]
    torch.save(
        {
            "actor": torch.cat([p.detach().flatten() for p in alg.actor.parameters()]),
            "norm_mean": alg.actor.obs_normalizer.mean.clone(),
            "seed": runner.cfg.seed,
            "mass_scale": torch.as_tensor(runner.env.sim.params.mass_scale),
            "env_steps": runner.env_steps,
        },
        os.path.join(out, f"rank{rank}.pt"),
    )


@pytest.mark.slow
@pytest.mark.parametrize("overlap", [False, True], ids=["serial", "overlap"])
def test_two_gloo_ranks_train_one_set_of_networks(tmp_path, overlap):
    # overlap: the PPO update's collectives run on the update thread while the next rollout is collected
    torch.multiprocessing.start_processes(
        _rank, args=(2, _free_port(), str(tmp_path), overlap), nprocs=2, start_method="spawn", join=True
    )
    r0, r1 = (torch.load(tmp_path / f"rank{r}.pt") for r in (0, 1))
    assert (r0["seed"], r1["seed"]) == (0, 1)  # each rank its own seed ...
    assert not torch.equal(r0["mass_scale"], r1["mass_scale"])  # ... and its own randomized worlds
    assert torch.equal(r0["actor"], r1["actor"])  # but one policy, bit for bit: the averaged updates
    assert torch.equal(r0["norm_mean"], r1["norm_mean"])  # normalizer statistics pooled too
    fresh = tiny_cfg()
    rollouts = 2 + overlap  # iterations (overlap collects one rollout ahead)
    assert r0["env_steps"] == rollouts * fresh.ppo.num_steps_per_env * fresh.num_envs * 2  # x T x N x ranks
    run = tmp_path / "run"
    assert (run / "experts/punch/model_2.pt").is_file()
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2  # rank 0 alone logs
    assert all(r["punch/learning_rate"] for r in rows)  # the expert was updated (collectively) every iteration


@pytest.mark.slow
def test_cli_gpus_launches_torchrun_ranks(tmp_path):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "env: {self_collision: false, num_threads: 1}\n"
        "ppo: {actor_hidden_dims: [32, 32], critic_hidden_dims: [32, 32], num_steps_per_env: 4,"
        " num_mini_batches: 2, num_learning_epochs: 2}\n"
    )
    cmd = [sys.executable, "-m", "rpgkit", "train", "experts", "--motions", str(SAMPLE), "--out", str(tmp_path / "r"),
           "--num-envs", "8", "--iterations", "1", "--config", str(cfg), "--device", "cpu", "--gpus", "2"]
    env = {**os.environ, "PYTHONPATH": REPO, "OMP_NUM_THREADS": "1"}
    env.pop("WORLD_SIZE", None)
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, timeout=600, check=False)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.count("trained 1 experts") == 1, p.stdout  # rank 0 reports
    assert "64 env steps" in p.stdout  # 1 iteration x 4 steps x 8 worlds x 2 ranks
    assert (tmp_path / "r/experts/punch/latest.pt").is_file()
