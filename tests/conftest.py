"""Shared fixtures. Real third-party data is found through ``RPGKIT_DATA`` (default ``../shared/data``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "egl")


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
