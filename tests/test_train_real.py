"""End to end on the real clips: the four fighting skills of the RPG manifest, one short iteration."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from _train_helpers import tiny_cfg

from rpgkit.policy import load_experts
from rpgkit.train.runner import train_experts

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_rpg_fight_manifest_trains_four_experts(rpgkit_data, tmp_path):
    # The shipped manifest, re-rooted at the data folder the fixture found.
    doc = yaml.safe_load((REPO / "datasets/manifests/rpg_fight.yaml").read_text())
    for entry in doc["motions"]:
        f = entry["file"]  # third-party clips: into the data folder; the project's own: beside the manifest
        entry["file"] = str(rpgkit_data / f.split("shared/data/", 1)[1]) if "shared/data/" in f else str(
            (REPO / "datasets/manifests" / f).resolve())
    manifest = tmp_path / "rpg_fight.yaml"
    manifest.write_text(yaml.safe_dump(doc))
    cfg = tiny_cfg(p_trans=0.05).replace(num_envs=8)
    runner = train_experts(manifest, tmp_path / "run", cfg, log=False)
    assert runner.skills == ["jump", "punch", "sword", "kick"]
    experts = load_experts(tmp_path / "run")
    assert sorted(experts) == sorted(runner.skills)
    assert all(e.obs_dim == 715 and e.num_actions == 23 for e in experts.values())
