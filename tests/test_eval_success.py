"""The success rule on real clips: surviving is not enough, the motion must be done (issue 13)."""

from __future__ import annotations

import pytest

from rpgkit.eval import metrics
from rpgkit.eval.evaluate import Method, Skill, evaluate, load_skill_motions
from rpgkit.eval.sim2sim import Schedule, Sim2SimRunner
from rpgkit.policy.asap import AsapTrackingPolicy
from rpgkit.policy.interface import FrozenReferencePolicy, ReferenceHoldPolicy, SwitchingPolicy, ZeroActionPolicy
from rpgkit.policy.loader import load_policy
from rpgkit.tracking.reference import ReferenceClip

ASAP_CLIP = "asap/g1/0-motions_raw_tairantestbed_smpl_video_{}_level1_filter_amass.pkl"


def test_hold_and_zero_fail_table_one_on_punch_kick_and_jump(rpgkit_data):
    skills = [Skill("punch", rpgkit_data / "pbhc/Hooks_punch.pkl"),
              Skill("kick", rpgkit_data / ASAP_CLIP.format("kick")),
              Skill("jump", rpgkit_data / ASAP_CLIP.format("jump_forward"))]
    methods = [Method("hold", ReferenceHoldPolicy(), ("hold",)), Method("zero", ZeroActionPolicy(), ("zero",))]
    tracking = evaluate(methods, skills, ("tracking",), keep_rollouts=False).tracking
    for m in ("hold", "zero"):
        for s in ("punch", "kick", "jump"):
            row = tracking[m][s]
            assert row["success"] == 0.0, (m, s, row)
            assert row["fail_time"] is not None and row["fail_time"] < 3.0
            assert row["E_gmpbpe"] > 150.0  # mm: far from the reference either way


@pytest.mark.slow
def test_a_stand_still_policy_fails_a_transition_into_a_jump(rpgkit_data):
    """jump -> jump with ASAP's jump expert succeeds (20 of 20 seeded switch times survive,
    ``benchmarks/results/eval_asap_transitions.md``); with the expert frozen at its clip's first frame
    after the switch, the robot still stands to the end (no fall: the paper's success) but never
    jumps again, so the trial fails."""
    skill = Skill("jump", rpgkit_data / ASAP_CLIP.format("jump_forward"))
    clip = ReferenceClip(load_skill_motions([skill])[0], name="jump")
    jump = AsapTrackingPolicy(rpgkit_data / "asap/policies/mimic_jump_forward_level1.onnx")
    runner = Sim2SimRunner([clip, clip])
    schedule = Schedule((0, 1), (1.0,))
    done = metrics.outcome(runner.run(SwitchingPolicy([jump, jump]), schedule))
    still = metrics.outcome(runner.run(SwitchingPolicy([jump, FrozenReferencePolicy(jump)]), schedule))
    print("jump -> jump:", done, "jump -> frozen jump:", still)
    assert done["success"] == 1.0, done
    assert still["survived"] == 1.0 and still["lost_tracking"] == 1.0 and still["success"] == 0.0, still
    assert still["fail_time"] > 1.0 + metrics.SuccessRule().settle
    assert isinstance(load_policy(f"frozen:asap:{rpgkit_data}/asap/policies/mimic_kick_level1.onnx"),
                      FrozenReferencePolicy)
