"""Expert checkpoints record the clips they trained on; a run's changed manifest is refused, not tracked."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml
from _train_helpers import SAMPLE, tiny_cfg

from rpgkit.errors import RpgkitError
from rpgkit.motionlib import load_motion
from rpgkit.motionlib.ground import grounded
from rpgkit.policy.checkpoint import load_expert_checkpoint
from rpgkit.policy.tracking_policy import load_tracking_policy
from rpgkit.train.runner import train_experts


def test_fingerprint_sees_the_trajectory_not_labels_or_rounding_noise():
    m = load_motion(SAMPLE)
    fp = m.fingerprint()
    assert len(fp) == 16 and fp == load_motion(SAMPLE).fingerprint()
    assert replace(m, skill="other", source="elsewhere").fingerprint() == fp
    assert replace(m, joint_pos=m.joint_pos + 1e-9).fingerprint() == fp  # below the 1e-5 rounding
    zeros = replace(m, joint_pos=np.zeros_like(m.joint_pos))
    assert replace(zeros, joint_pos=-zeros.joint_pos).fingerprint() == zeros.fingerprint()  # -0.0 == 0.0
    assert replace(m, joint_pos=m.joint_pos + 1e-3).fingerprint() != fp
    assert m.cut(0.0, m.duration / 2).fingerprint() != fp
    assert replace(m, fps=m.fps / 2).fingerprint() != fp


@pytest.fixture()
def run_with_manifest(tmp_path):
    clip = tmp_path / "clips/punch.npz"
    clip.parent.mkdir()
    load_motion(SAMPLE).save(clip)
    manifest = tmp_path / "clips/fight.yaml"
    manifest.write_text(yaml.safe_dump({"motions": [{"file": "punch.npz", "skill": "punch"}]}))
    train_experts(manifest, tmp_path / "run", tiny_cfg(), log=False)
    return tmp_path / "run", clip


def test_expert_records_the_grounded_clip_it_tracked(run_with_manifest):
    run, clip = run_with_manifest
    (rec,) = load_expert_checkpoint(run / "experts/punch")["clips"]
    raw = load_motion(clip)
    assert rec["num_frames"] == raw.num_frames
    assert rec["fingerprint"] == grounded(raw).fingerprint() != raw.fingerprint()  # as trained: grounded
    load_tracking_policy(run / "experts/punch")  # the run's manifest still names that clip


def test_a_changed_manifest_clip_is_refused_where_the_run_supplies_the_clips(run_with_manifest):
    run, clip = run_with_manifest
    m = load_motion(clip)
    m.cut(0.0, m.duration / 2).save(clip)  # the manifest's file is replaced after training
    with pytest.raises(RpgkitError, match=r"expert 'punch' trained on .*frames.* but .*config\.yaml's motions"):
        load_tracking_policy(run / "experts/punch")
    from rpgkit.train.gating_runner import GatingConfig, build_gating_env

    with pytest.raises(RpgkitError, match=r"experts/punch: expert 'punch' trained on"):
        build_gating_env(run, GatingConfig.from_dict({"num_envs": 2}))
    # clips a caller passes on purpose are taken (the evaluator scores experts on other clips)
    assert load_tracking_policy(run / "experts/punch", motions=clip).lib.motions[0].num_frames < m.num_frames


def test_each_checkpoint_file_is_read_once(run_with_manifest, monkeypatch):
    import torch

    from rpgkit.policy.loader import load_rpgkit_checkpoint

    run, clip = run_with_manifest
    reads, real_load = [], torch.load
    monkeypatch.setattr(torch, "load", lambda f, *a, **k: reads.append(str(f)) or real_load(f, *a, **k))
    assert load_tracking_policy(run / "experts/punch").skills == ("punch",)
    assert len(reads) == 1
    assert load_rpgkit_checkpoint(run / "experts/punch", motions=[load_motion(clip)]).skills == ("punch",)
    assert len(reads) == 2  # the evaluator's loader reads the head once and builds from it
