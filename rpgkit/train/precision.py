"""bf16 autocast of the PPO update with the output layers kept in float32.

rsl-rl's ``use_mixed_precision`` runs the whole update under ``torch.autocast(bfloat16)``, so the action
mean and the value come out of a bf16 matmul: about three significant digits. PPO divides two
probabilities of the same action (the ratio, clipped at 1 +- 0.2) and rsl-rl's adaptive rate reads the KL
of the mean against the stored one, so a 0.3 % rounding of a mean of 2-3 action units, over 23 actions at
a noise of 0.3, moves the ratio by a few per cent and the KL by about its target. The hidden layers hold
almost all of the FLOPs (715 x 512 of the first layer against 128 x 23 of the head), so only the heads
are taken out of autocast: the speed stays, the quantities PPO compares are float32.
"""

from __future__ import annotations

import torch
from torch import nn


class Float32Linear(nn.Linear):
    """``nn.Linear`` that computes in float32 even inside an autocast region (same parameters and
    state-dict keys as ``nn.Linear``, so checkpoints do not change)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(device_type=x.device.type, enabled=False):
            return super().forward(x.float())


def keep_head_float32(model: nn.Module) -> nn.Module:
    """Replace the last ``nn.Linear`` of ``model.mlp`` (an rsl-rl ``MLPModel``) by a ``Float32Linear``
    holding the same weights; returns ``model``."""
    mlp = model.mlp
    idx = max(i for i, m in enumerate(mlp) if isinstance(m, nn.Linear))
    old = mlp[idx]
    if isinstance(old, Float32Linear):
        return model
    new = Float32Linear(old.in_features, old.out_features, bias=old.bias is not None,
                        device=old.weight.device, dtype=old.weight.dtype)
    new.load_state_dict(old.state_dict())
    mlp[idx] = new
    return model


def bf16_is_fast(device: str) -> bool:
    """Whether bf16 matmuls run natively on ``device``: always on CUDA; on a CPU only with AVX512-BF16 or
    AMX. Elsewhere torch emulates them, and the update is slower, not faster (an AVX2 EPYC: 10.8 s per
    update in bf16 against 2.4 s in float32, docs/training.md)."""
    if not str(device).startswith("cpu"):
        return True
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())
