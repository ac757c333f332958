"""Control pipeline state machine (dummy policies) and the real combo in MuJoCo (ASAP policies)."""

from __future__ import annotations

import numpy as np
import pytest

from rpgkit.deploy.commands import ControlCommand, ScriptedTimeline
from rpgkit.deploy.driver import SimConfig, run_sim
from rpgkit.deploy.pipeline import ControlPipeline, Mode, PipelineConfig, SkillEntry, SkillLibrary
from rpgkit.errors import UnknownNameError
from rpgkit.motionlib import RobotMotion
from rpgkit.policy.interface import ControlSpec, PolicyOutput
from rpgkit.robot import RobotMeasurement
from rpgkit.tracking.reference import ReferenceClip


class Marker:
    """A policy whose target is a constant marker, counting resets and remembering what it saw."""

    def __init__(self, robot, value: float, name: str = "marker") -> None:
        self.name = name
        self.control = ControlSpec.of_robot(robot)
        self.value = value
        self.resets = 0
        self.seen = []
        self.command = None

    def reset(self) -> None:
        self.resets += 1

    def set_command(self, lin_vel, yaw_rate) -> None:
        self.command = (tuple(lin_vel), yaw_rate)

    def act(self, inp) -> PolicyOutput:
        self.seen.append(inp)
        a = np.full(23, self.value)
        return PolicyOutput(a, self.control.joint_target(a), np.array([self.value]))


def _clip(robot, seconds: float) -> ReferenceClip:
    n = int(seconds * 30) + 1
    motion = RobotMotion(
        fps=30.0,
        robot="g1_23dof",
        joint_names=robot.joint_names,
        joint_pos=np.tile(robot.default_joint_pos, (n, 1)),
        root_pos=np.tile([0, 0, 0.78], (n, 1)),
        root_quat=np.tile([1.0, 0, 0, 0], (n, 1)),
    )
    return ReferenceClip(motion, robot)


def _meas(robot, ang_vel=0.0) -> RobotMeasurement:
    return RobotMeasurement(
        robot.default_joint_pos.copy(),
        np.zeros(23),
        np.array([0, 0, 0.78]),
        np.array([1.0, 0, 0, 0]),
        np.zeros(3),
        np.array([ang_vel, 0, 0]),
        np.array([0, 0, -1.0]),
    )


@pytest.fixture
def rig(robot23):
    loco = Marker(robot23, 0.0, "loco")
    jump, punch = Marker(robot23, 1.0, "jump"), Marker(robot23, 2.0, "punch")
    lib = SkillLibrary(
        (SkillEntry("jump", jump, 0, _clip(robot23, 1.0)), SkillEntry("punch", punch, 0, _clip(robot23, 10.0)))
    )
    cfg = PipelineConfig(stance_blend=0.1, stance_min=0.2, stance_max=1.0)
    return robot23, ControlPipeline(lib, loco, cfg), loco, jump, punch


def _value(out, robot) -> float:
    return float(np.round((out.joint_target - robot.default_joint_pos)[0] / 0.25, 6))


def test_hold_switch_release_return_through_stance(rig):
    robot, pipe, loco, jump, punch = rig
    m = _meas(robot)
    out = pipe.step(0.0, ControlCommand(lin_vel=(0.3, 0.0)), m)
    assert out.mode is Mode.LOCOMOTION and _value(out, robot) == 0.0 and loco.command == ((0.3, 0.0), 0.0)
    out = pipe.step(0.02, ControlCommand(skill="jump"), m)  # pressed: answered on the same step
    assert out.mode is Mode.SKILL and out.skill == "jump" and _value(out, robot) == 1.0
    assert jump.resets == 1 and jump.seen[-1].time == 0.0 and jump.seen[-1].reference.time == 0.0
    out = pipe.step(0.04, ControlCommand(skill="jump"), m)
    assert jump.seen[-1].time == pytest.approx(0.02) and jump.seen[-1].last_action[0] == 1.0
    out = pipe.step(0.06, ControlCommand(skill="punch"), m)  # another button: switch at once
    assert out.skill == "punch" and punch.seen[-1].time == 0.0 and punch.seen[-1].last_action[0] == 0.0
    out = pipe.step(0.08, ControlCommand(), m)  # released: stance, blending from punch's targets
    assert out.mode is Mode.STANCE and 0.0 < _value(out, robot) <= 2.0 and loco.command == ((0.0, 0.0), 0.0)
    out = pipe.step(0.2, ControlCommand(lin_vel=(0.5, 0.0)), m)
    assert out.mode is Mode.STANCE and _value(out, robot) == 0.0  # blend over, still a stance (min 0.2 s)
    out = pipe.step(0.3, ControlCommand(lin_vel=(0.5, 0.0)), m)
    assert out.mode is Mode.LOCOMOTION and loco.command == ((0.5, 0.0), 0.0)
    ev = pipe.events
    assert [(e.source, e.target) for e in ev] == [("locomotion", "jump"), ("jump", "punch"), ("punch", "locomotion")]
    assert ev[0].response_latency == 0.0 and ev[2].settle_latency == pytest.approx(0.22)
    assert ev[1].settle_latency == 0.0  # at the reference already


def test_stance_waits_for_a_steady_robot(rig):
    robot, pipe, *_ = rig
    pipe.step(0.0, ControlCommand(skill="punch"), _meas(robot))
    pipe.step(0.02, ControlCommand(), _meas(robot))
    assert pipe.step(0.5, ControlCommand(), _meas(robot, ang_vel=2.0)).mode is Mode.STANCE  # still swaying
    assert pipe.step(1.03, ControlCommand(), _meas(robot, ang_vel=2.0)).mode is Mode.LOCOMOTION  # stance_max


def test_clip_end_returns_and_needs_a_new_press(rig):
    robot, pipe, loco, jump, _ = rig
    m = _meas(robot)
    t = 0.0
    while t < 1.0:
        assert pipe.step(t, ControlCommand(skill="jump"), m).mode is Mode.SKILL
        t = round(t + 0.02, 6)
    assert pipe.step(1.0, ControlCommand(skill="jump"), m).mode is Mode.STANCE  # clip (1 s) is over
    assert pipe.step(1.6, ControlCommand(skill="jump"), m).mode is Mode.LOCOMOTION  # still held: no replay
    pipe.step(1.62, ControlCommand(), m)
    assert pipe.step(1.64, ControlCommand(skill="jump"), m).mode is Mode.SKILL  # pressed again


def test_gated_policy_is_not_reset_between_its_skills(robot23):
    gate = Marker(robot23, 3.0, "gate")
    lib = SkillLibrary.from_gated(gate, ("jump", "punch"), [_clip(robot23, 2.0), _clip(robot23, 2.0)])
    pipe = ControlPipeline(lib, Marker(robot23, 0.0))
    m = _meas(robot23)
    out = pipe.step(0.0, ControlCommand(skill="jump"), m)
    assert gate.seen[-1].skill == 0 and gate.resets == 1 and out.gate_weights is not None
    pipe.step(0.02, ControlCommand(skill="punch"), m)
    assert gate.seen[-1].skill == 1 and gate.seen[-1].time == 0.0 and gate.resets == 1
    assert gate.seen[-1].last_action[0] == 3.0  # the gate keeps its own last action across the switch


def test_estop_latches_damping_and_unknown_skill(rig):
    robot, pipe, *_ = rig
    m = _meas(robot)
    with pytest.raises(UnknownNameError, match="valid skills"):
        pipe.step(0.0, ControlCommand(skill="uppercut"), m)
    pipe.step(0.02, ControlCommand(skill="punch"), m)
    out = pipe.step(0.04, ControlCommand(estop=True), m)
    assert out.mode is Mode.DAMPING and np.all(out.kp == 0) and np.all(out.kd == 8.0)
    assert pipe.step(0.06, ControlCommand(skill="jump"), m).mode is Mode.DAMPING


@pytest.mark.slow
def test_asap_combo_in_mujoco_no_fall(rpgkit_data, tmp_path):
    from rpgkit.policy.locomotion import AsapDecLocoPolicy

    g1, pol = rpgkit_data / "asap/g1", rpgkit_data / "asap/policies"
    manifest = tmp_path / "skills.yaml"
    manifest.write_text(
        "skills:\n"
        f"  - {{name: jump, motion: {g1}/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl,"
        f" policy: 'asap:{pol}/mimic_jump_forward_level1.onnx'}}\n"
        f"  - {{name: kick, motion: {g1}/0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl,"
        f" policy: 'asap:{pol}/mimic_kick_level1.onnx'}}\n"
    )
    lib = SkillLibrary.from_manifest(manifest)
    pipe = ControlPipeline(lib, AsapDecLocoPolicy(pol / "dec_loco_g1_29dof.onnx"))
    script = ScriptedTimeline.from_dict(
        {
            "duration": 12.0,
            "events": [
                {"at": 0.0, "stand": True},
                {"at": 1.0, "hold": "jump"},
                {"at": 3.0, "hold": "kick"},
                {"at": 6.0, "release": True},
                {"at": 8.0, "walk": [0.4, 0.0, 0.0]},
            ],
        }
    )
    video = tmp_path / "combo.mp4"
    # Software rendering is slow on CI machines: a small 1 fps video is enough to check the writer.
    rep = run_sim(pipe, script, SimConfig(video_fps=1, width=160, height=120), video=video)
    assert rep.falls == []
    assert video.stat().st_size > 1_000
    s = rep.summary()
    assert [(e["from"], e["to"]) for e in s["switches"]] == [
        ("locomotion", "jump"),
        ("jump", "kick"),
        ("kick", "locomotion"),
    ]
    assert all(e["response_ms"] == 0.0 for e in s["switches"])
    modes = rep.arrays["mode"]
    assert modes[int(2.0 / 0.02)] == "skill" and modes[int(7.9 / 0.02)] == "locomotion"
    x = rep.arrays["root_pos"][:, 0]
    assert x[-1] - x[int(8.0 / 0.02)] > 0.5  # walks forward at the end
