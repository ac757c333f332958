"""Every committed recipe under benchmarks/ still parses: a renamed or removed config field fails here,
not hours into someone's reproduction of a run."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rpgkit.motionlib.manifest import read_manifest
from rpgkit.train.config import TrainConfig
from rpgkit.train.gating_runner import GatingConfig

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
YAMLS = sorted([*BENCH.glob("*.yaml"), *(BENCH / "ablations").glob("*.yaml")])
MANIFESTS = [p for p in YAMLS if "motions" in (yaml.safe_load(p.read_text()) or {})]  # clip lists, not recipes
GATING = [p for p in YAMLS if p.name.startswith("gating_")]
TRAIN = [p for p in YAMLS if p not in MANIFESTS and p not in GATING]


def test_the_recipes_are_found():
    assert len(TRAIN) >= 20 and GATING and len(MANIFESTS) >= 4, (TRAIN, GATING, MANIFESTS)


@pytest.mark.parametrize("path", TRAIN, ids=lambda p: p.relative_to(BENCH).as_posix())
def test_train_recipe_parses(path):
    cfg = TrainConfig.from_yaml(path)
    assert cfg.num_envs > 0 and cfg.ppo.num_steps_per_env > 0


@pytest.mark.parametrize("path", GATING, ids=lambda p: p.name)
def test_gating_recipe_parses(path):
    assert GatingConfig.from_yaml(path).num_envs > 0


@pytest.mark.parametrize("path", MANIFESTS, ids=lambda p: p.relative_to(BENCH).as_posix())
def test_benchmark_manifest_parses(path):
    # skip_missing: the structure is checked here; the clips live in the team's data folder
    entries = read_manifest(path, skip_missing=True)
    assert all(e.skill for e in entries)
