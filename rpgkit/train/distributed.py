"""Data-parallel expert training over several processes, with ``torchrun`` semantics.

Each process (rank) reads ``WORLD_SIZE``, ``RANK`` and ``LOCAL_RANK`` from its environment (``torchrun``
sets them; ``rpgkit train experts --gpus N`` runs ``torch.distributed.run`` for you), simulates its own
``num_envs`` worlds with its own seed (``seed + rank``) on its own device (``cuda:LOCAL_RANK``), and joins
one process group: NCCL on GPUs, gloo on the CPU. rsl-rl-lib's ``PPO`` (``multi_gpu_cfg``) then averages
the gradients, the KL divergence and the observation-normalizer statistics over the ranks and takes the
learning rate from rank 0, so every rank holds the same networks; rank 0 alone writes checkpoints and logs.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

import torch

from rpgkit.errors import RpgkitError


@dataclass(frozen=True)
class DistContext:
    """Where this process stands in a data-parallel run (world_size 1: a plain single-process run)."""

    world_size: int = 1
    rank: int = 0
    local_rank: int = 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @staticmethod
    def from_env(environ=None) -> DistContext:
        """The torchrun variables of ``environ`` (default ``os.environ``); absent means one process."""
        env = os.environ if environ is None else environ
        try:
            ws = int(env.get("WORLD_SIZE", "1"))
            rank = int(env.get("RANK", "0"))
            local = int(env.get("LOCAL_RANK", str(rank)))
        except ValueError as e:
            raise RpgkitError(f"WORLD_SIZE/RANK/LOCAL_RANK must be integers ({e})") from e
        if ws < 1 or not 0 <= rank < ws or not 0 <= local < ws:
            raise RpgkitError(f"inconsistent torchrun environment: WORLD_SIZE={ws}, RANK={rank}, LOCAL_RANK={local}")
        return DistContext(ws, rank, local)

    def device(self, device: str) -> str:
        """This rank's torch device: ``cuda`` becomes ``cuda:LOCAL_RANK``; ``cpu`` stays."""
        if not self.enabled or not str(device).startswith("cuda"):
            return device
        return f"cuda:{self.local_rank}"

    def backend(self, device: str) -> str:
        return "nccl" if str(device).startswith("cuda") else "gloo"

    def init(self, device: str) -> str:
        """Join the process group (a no-op for one process); returns this rank's device."""
        dev = self.device(device)
        if not self.enabled or torch.distributed.is_initialized():
            return dev
        if dev.startswith("cuda"):
            torch.cuda.set_device(dev)
        torch.distributed.init_process_group(backend=self.backend(dev), rank=self.rank, world_size=self.world_size)
        return dev

    def close(self) -> None:
        if self.enabled and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()

    def multi_gpu_cfg(self) -> dict | None:
        """rsl-rl-lib ``PPO(multi_gpu_cfg=...)``."""
        if not self.enabled:
            return None
        return {"global_rank": self.rank, "local_rank": self.local_rank, "world_size": self.world_size}

    def min(self, x: torch.Tensor) -> torch.Tensor:
        """Element-wise minimum of ``x`` over the ranks (``x`` itself for one process)."""
        if not self.enabled:
            return x
        x = x.clone()
        torch.distributed.all_reduce(x, op=torch.distributed.ReduceOp.MIN)
        return x

    def sum(self, x: torch.Tensor) -> torch.Tensor:
        """Element-wise sum of ``x`` over the ranks."""
        if not self.enabled:
            return x
        x = x.clone()
        torch.distributed.all_reduce(x, op=torch.distributed.ReduceOp.SUM)
        return x


def launch(nproc: int, argv: list[str]) -> int:
    """Run ``python -m rpgkit ARGV`` in ``nproc`` processes through ``torch.distributed.run`` (a local,
    standalone rendezvous) and wait for them; returns the exit code (0 when every rank succeeded)."""
    if nproc < 1:
        raise RpgkitError(f"--gpus must be >= 1, got {nproc}")
    from torch.distributed import run as torchrun

    args = torchrun.get_args_parser().parse_args(
        ["--standalone", f"--nproc-per-node={nproc}", "--module", "rpgkit", *argv]
    )
    try:
        torchrun.run(args)
    except Exception as e:  # ChildFailedError: the failing rank's traceback is already on stderr
        print(f"rpgkit: distributed training failed: {type(e).__name__}", file=sys.stderr)
        return 1
    return 0
