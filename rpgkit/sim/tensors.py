"""Moving a sim backend's arrays into torch and back without copies where the devices agree.

``MujocoCpuSim`` hands out numpy arrays, ``MjxSim`` JAX arrays (on the GPU or JAX's CPU device). Both
reach torch through :func:`as_tensor`: numpy by ``torch.from_numpy``, JAX by DLPack, so a GPU state stays
on the GPU and is shared, not copied; a copy happens only when the dtype or the device differs.
"""

from __future__ import annotations

import numpy as np
import torch


def as_tensor(x, device: str | torch.device, dtype: torch.dtype | None = torch.float32) -> torch.Tensor:
    """``x`` (numpy array, torch tensor or any DLPack array, e.g. a ``jax.Array``) as a torch tensor on
    ``device``; ``dtype=None`` keeps the dtype (e.g. for bool masks)."""
    if isinstance(x, torch.Tensor):
        t = x
    elif isinstance(x, np.ndarray):
        t = torch.from_numpy(x)
    else:
        t = torch.from_dlpack(x)
    return t.to(device=device, dtype=dtype) if dtype is not None else t.to(device=device)


def as_numpy(x, dtype=np.float64) -> np.ndarray:
    """``x`` (torch tensor on any device, numpy or JAX array) as a numpy array of ``dtype``."""
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=dtype)
