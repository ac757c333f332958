"""Session builders: skills from an expert run folder, the e-stop path of the robot loop."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from test_deploy_bridge import FakeDds
from test_gating_policy import expert_checkpoint

from rpgkit.deploy.bridge import BridgeMode, RobotBridge, standing_lowstate
from rpgkit.deploy.commands import ScriptedTimeline
from rpgkit.deploy.driver import run_robot
from rpgkit.deploy.pipeline import ControlPipeline, Mode
from rpgkit.deploy.session import command_source, load_skill_library
from rpgkit.errors import RpgkitError
from rpgkit.motionlib import load_motion

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def expert_run(tmp_path_factory, robot23):
    root = tmp_path_factory.mktemp("run")
    punch = load_motion(REPO / "datasets/samples/punch_keyframed.npz")
    items = []
    for i, s in enumerate(("kick", "punch")):
        replace(punch, skill=s).save(root / f"{s}.npz")
        items.append({"file": f"{s}.npz", "skill": s})
        (root / "experts" / s).mkdir(parents=True)
        torch.save(expert_checkpoint(s, i, robot23), root / "experts" / s / "latest.pt")
    (root / "motions.yaml").write_text(yaml.safe_dump({"motions": items}))
    (root / "config.yaml").write_text(yaml.safe_dump({"motions": str(root / "motions.yaml")}))
    return root


def test_expert_run_gives_one_policy_per_skill(expert_run):
    lib = load_skill_library(expert_run)
    assert lib.names == ("kick", "punch")
    kick, punch = lib.entries
    assert kick.policy is not punch.policy and not kick.policy.gated
    assert kick.clip.duration == pytest.approx(3.0)
    with pytest.raises(RpgkitError, match="not found"):
        load_skill_library(expert_run / "nope")
    with pytest.raises(RpgkitError, match="exactly one command source"):
        command_source(None, False, None, lib.names)


def test_skills_subset_loads_only_those_experts_grounded_as_trained(expert_run, tmp_path):
    # Only punch's clip is on this machine: --skills punch must not need kick's.
    (tmp_path / "punch.npz").write_bytes((expert_run / "punch.npz").read_bytes())
    only_punch = tmp_path / "punch_only.yaml"
    only_punch.write_text(yaml.safe_dump({"motions": [{"file": "punch.npz", "skill": "punch"}]}))
    with pytest.raises(RpgkitError, match="kick"):
        load_skill_library(expert_run, motions=only_punch)
    lib = load_skill_library(expert_run, motions=only_punch, only=["punch"])
    assert lib.names == ("punch",)
    # The caller's clip is grounded like the run's own (config.yaml) clip, as training grounded it.
    own = load_skill_library(expert_run, only=["punch"]).entries[0].clip.motion
    passed = lib.entries[0].clip.motion
    raw = load_motion(expert_run / "punch.npz")
    assert abs(own.meta["ground_offset_m"]) > 1e-4  # the keyframed punch does need a shift
    np.testing.assert_allclose(passed.root_pos, own.root_pos, atol=1e-9)
    assert not np.allclose(passed.root_pos, raw.root_pos)
    with pytest.raises(RpgkitError, match=r"unknown skill 'sword'; valid skills: \['kick', 'punch'\]"):
        load_skill_library(expert_run, only=["sword"])


class _StillLoco:
    """Locomotion stand-in: hold the default pose (the loop, not the policy, is under test)."""

    def __init__(self, robot) -> None:
        from rpgkit.policy.interface import ZeroActionPolicy

        self._p = ZeroActionPolicy(robot)
        self.name, self.control = "still", self._p.control

    def reset(self) -> None:
        pass

    def set_command(self, lin_vel, yaw_rate) -> None:
        pass

    def act(self, inp):
        return self._p.act(inp)


def test_robot_loop_estop_latches_damping(expert_run, robot23):
    lib = load_skill_library(expert_run)
    pipe = ControlPipeline(lib, _StillLoco(robot23))
    t = {"now": 0.0}
    dds = FakeDds(standing_lowstate(robot23, 0.0))

    def clock():
        return t["now"]

    def sleep(dt):
        t["now"] += dt
        dds.state = replace(dds.state, stamp=t["now"])

    bridge = RobotBridge(robot23, dds, clock=clock)
    script = ScriptedTimeline.from_dict(
        {
            "duration": 0.2,
            "events": [{"at": 0.0, "stand": True}, {"at": 0.06, "hold": "kick"}, {"at": 0.1, "estop": True}],
        }
    )
    seen = run_robot(pipe, bridge, script, clock=clock, sleep=sleep)
    assert seen["active"] == 50 and seen["estop"] == 50  # 5 control steps x 10 bridge steps each
    assert bridge.mode is BridgeMode.ESTOP and pipe.mode is Mode.DAMPING
    assert dds.sent[-1].damping and np.all(dds.sent[-1].kp == 0)
