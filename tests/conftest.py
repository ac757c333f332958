"""Shared fixtures. Real third-party data is found through ``RPGKIT_DATA`` (default ``../shared/data``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "egl")
# MJX tests (test_sim_mjx.py) on JAX's CPU device: XLA's cheapest code generation compiles the G1 step
# about 3x faster, the right trade for a few hundred steps; compiled programs are kept across runs.
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(Path.home() / ".cache" / "rpgkit" / "jax"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")


def _data_dir() -> Path:
    return Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data")).resolve()


@pytest.fixture(scope="session")
def rpgkit_data() -> Path:
    """The real-data folder (bandai/, asap/, pbhc/, video/). Fails under CI=true when it is missing."""
    path = _data_dir()
    if not (path / "README.md").is_file():
        msg = f"real test data not found at {path} (set RPGKIT_DATA)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return path


@pytest.fixture(scope="session")
def robot23():
    from rpgkit.robot import load_robot

    return load_robot("g1_23dof")
