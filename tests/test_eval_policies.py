"""rpgkit expert checkpoints behind the evaluator's policy interface, and gate weights -> plot."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_eval_sim2sim import jump_clip, standing_clip

from rpgkit.errors import RpgkitError
from rpgkit.eval.evaluate import Evaluation, write_gating_summaries, write_plots
from rpgkit.eval.sim2sim import Schedule, Sim2SimConfig, Sim2SimRunner
from rpgkit.policy.interface import ControlSpec, PolicyOutput, ZeroActionPolicy
from rpgkit.policy.loader import load_policy
from rpgkit.robot import load_robot


def _write_checkpoint(path, gains="pbhc", pose="pbhc"):
    """A real rpgkit expert checkpoint (rsl-rl MLP actor) whose output layer is zero: action = 0."""
    from rpgkit.policy.checkpoint import build_actor
    from rpgkit.tracking.observations import actor_layout
    from rpgkit.train import TrainConfig

    robot = load_robot("g1_23dof", gains=gains, default_pose=pose)
    layout = actor_layout(robot.num_joints)
    dim = sum(s for _, s in layout)
    actor, _ = build_actor(dim, robot.num_joints, (32, 16), "elu", 1.0, True)
    sd = actor.state_dict()
    last = [k for k in sd if k.endswith("weight") and sd[k].shape[0] == robot.num_joints][-1]
    sd[last].zero_()
    sd[last.replace("weight", "bias")].zero_()
    torch.save({
        "actor_state_dict": sd, "obs_layout": {"policy": layout}, "joint_names": list(robot.joint_names),
        "skill": "stand", "kp": robot.kp.tolist(), "kd": robot.kd.tolist(), "action_scale": 0.25,
        "default_joint_pos": robot.default_joint_pos.tolist(), "robot": "g1_23dof", "gains": gains,
        "config": TrainConfig().to_dict(), "iteration": 7, "actor_hidden_dims": [32, 16], "activation": "elu",
    }, path)
    return robot


def test_rpgkit_checkpoint_runs_with_its_own_gains_and_pose(tmp_path):
    robot = _write_checkpoint(tmp_path / "latest.pt")
    clip = standing_clip(0.6)
    with pytest.raises(RpgkitError, match="reference motion"):
        load_policy(str(tmp_path / "latest.pt"))  # no run folder and no clips given
    for spec in (str(tmp_path / "latest.pt"), str(tmp_path)):
        policy = load_policy(spec, motions=[clip.motion])
        assert policy.name == "stand" and policy.skills == ("stand",)
        np.testing.assert_allclose(policy.control.kp, robot.kp)
        np.testing.assert_allclose(policy.control.default_joint_pos, robot.default_joint_pos)  # PBHC arms bent
        assert policy.control.control_dt == pytest.approx(0.02)
    runner = Sim2SimRunner([clip], Sim2SimConfig(sim_dt=0.002))
    r = runner.run(policy, stop_on_fall=False)
    assert np.all(r.action == 0.0)
    # Same physics as a zero-action policy with the checkpoint's (PBHC) gains and pose.
    r0 = runner.run(ZeroActionPolicy(robot), stop_on_fall=False)
    np.testing.assert_allclose(r.joint_pos, r0.joint_pos, atol=1e-5)  # float32 checkpoint gains
    np.testing.assert_allclose(r.joint_target[0], robot.default_joint_pos, atol=1e-6)


def test_rpgkit_onnx_export_runs_like_its_checkpoint(tmp_path):
    from rpgkit.policy.onnx import PolicyMetadata, export_onnx
    from rpgkit.policy.tracking_policy import exportable
    from rpgkit.tracking.observations import actor_layout

    robot = _write_checkpoint(tmp_path / "latest.pt")
    clip = jump_clip()
    torch_policy = load_policy(str(tmp_path / "latest.pt"), motions=[clip.motion])
    # Give the network non-zero output so the comparison means something.
    with torch.no_grad():
        for p in torch_policy.net.actor.parameters():
            p.add_(0.01 * torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())))
    module, outputs = exportable(torch_policy.net)
    meta = PolicyMetadata.for_robot(robot, kind="expert", obs_terms=actor_layout(robot.num_joints),
                                    extra={"skill": "jump"})
    onnx_path = export_onnx(module, meta, tmp_path / "expert.onnx", output_names=outputs)
    onnx_policy = load_policy(str(onnx_path), motions=[clip.motion])
    assert onnx_policy.skills == ("jump",)
    runner = Sim2SimRunner([clip])
    r_torch = runner.run(torch_policy, stop_on_fall=False)
    r_onnx = runner.run(onnx_policy, stop_on_fall=False)
    assert np.abs(r_torch.action).max() > 1e-3
    np.testing.assert_allclose(r_onnx.action[:20], r_torch.action[:20], atol=1e-4)


class _FakeGate:
    """Blends nothing, but reports gate weights like a gating bundle: upper/lower one-hot on the skill."""

    def __init__(self, n_skills: int) -> None:
        self.name = "gate"
        self.control = ControlSpec.of_robot(load_robot("g1_23dof", gains="hold"))
        self.n = n_skills

    def reset(self) -> None:
        pass

    def act(self, inp) -> PolicyOutput:
        w = np.zeros(2 * self.n)
        w[inp.skill] = 0.8
        w[(inp.skill + 1) % self.n] = 0.2
        w[self.n + inp.skill] = 1.0
        c = self.control
        action = (inp.reference.joint_pos - c.default_joint_pos) / c.action_scale
        return PolicyOutput(action, c.joint_target(action), gate_weights=w)


def test_gate_weights_are_recorded_and_plotted(tmp_path):
    clips = [standing_clip(1.0), jump_clip()]
    r = Sim2SimRunner(clips).run(_FakeGate(2), Schedule((0, 1), (0.5,)), stop_on_fall=False)
    w = r.arrays["gate_weights"]
    assert w.shape == (r.num_steps, 4)
    assert w[0, 0] == 0.8 and w[-1, 1] == 0.8 and w[-1, 3] == 1.0
    ev = Evaluation(["stand", "jump"], Sim2SimConfig(), 1, 0, {}, {}, {},
                    {("gate", "transition", "stand", "jump", 0): r})
    paths = write_plots(ev, tmp_path)
    assert [p.name for p in paths] == ["transition_gate_stand_to_jump.png", "gating_gate_stand_to_jump.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert [p.name for p in write_plots(ev, tmp_path / "g", tracking=False)] == ["gating_gate_stand_to_jump.png"]
    # without --plots a gate gets one summary figure per method, next to the JSON
    summary = write_gating_summaries(ev, tmp_path / "r.json")
    assert [p.name for p in summary] == ["r_gating_gate.png"] and summary[0].stat().st_size > 10_000
    plain = Evaluation(["stand", "jump"], Sim2SimConfig(), 1, 0, {}, {}, {},
                       {("gate", "tracking", "jump", "jump", 0): r})
    # Table I only: the tracking rollouts, on the grid's diagonal
    assert [p.name for p in write_gating_summaries(plain, tmp_path / "t.json")] == ["t_gating_gate.png"]
    assert write_gating_summaries(Evaluation(["stand"], Sim2SimConfig(), 1, 0, {}, {}, {}, {}), tmp_path / "n") == []


def test_an_expert_run_folder_gives_its_clip_grounded_as_in_training(tmp_path):
    """``rpgkit train`` grounds its clips (``env.ground_reference``); an expert loaded from its run folder
    must see the same reference, not the clip as stored (here lifted 10 cm)."""
    import dataclasses

    import yaml

    from rpgkit.motionlib import MotionLib
    from rpgkit.motionlib.ground import ground_offset

    clip = standing_clip(0.6).motion
    lifted = dataclasses.replace(clip, root_pos=clip.root_pos + [0.0, 0.0, 0.1], body_pos_w=None, skill="stand")
    lifted.save(tmp_path / "stand.npz")
    dz = ground_offset(MotionLib.load(str(tmp_path / "stand.npz"), robot="g1_23dof").motions[0])
    assert dz < -0.05  # the stored clip floats
    (tmp_path / "experts" / "stand").mkdir(parents=True)
    _write_checkpoint(tmp_path / "experts" / "stand" / "policy.pt")
    for ground, shift in ((True, dz), (False, 0.0)):
        (tmp_path / "config.yaml").write_text(yaml.safe_dump(
            {"config": {"env": {"ground_reference": ground}}, "motions": str(tmp_path / "stand.npz")}))
        policy = load_policy(str(tmp_path / "experts" / "stand"))
        z = float(policy.lib.motions[0].root_pos[0, 2])
        assert z == pytest.approx(float(lifted.root_pos[0, 2]) + shift, abs=1e-6)


def test_an_expert_observes_the_clip_it_is_scored_against_not_its_runs(tmp_path):
    """Given the evaluation's clips, an expert observes its skill's clip there, not the one its run's
    config.yaml names: that is a manifest path whose file may have changed since training (as the kick
    of rpg_fight_clean.yaml did), and the observed and scored clips would then differ silently."""
    import dataclasses

    import yaml

    clip = standing_clip(0.6).motion
    trained = dataclasses.replace(clip, skill="stand")
    trained.save(tmp_path / "stand.npz")
    (tmp_path / "experts" / "stand").mkdir(parents=True)
    _write_checkpoint(tmp_path / "experts" / "stand" / "policy.pt")
    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"motions": str(tmp_path / "stand.npz")}))
    scored = dataclasses.replace(clip, root_pos=clip.root_pos + [0.3, 0.0, 0.0], body_pos_w=None, skill="other")
    policy = load_policy(str(tmp_path / "experts" / "stand"), motions=[scored])
    np.testing.assert_allclose(policy.lib.motions[0].root_pos, scored.root_pos)
    assert policy.lib.motions[0].skill == "stand"  # one clip: relabelled to the expert's skill
    own = load_policy(str(tmp_path / "experts" / "stand"))  # no clips given: the run's
    np.testing.assert_allclose(own.lib.motions[0].root_pos[:, :2], trained.root_pos[:, :2])
