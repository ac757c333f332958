"""rpgkit.sim.mjx_backend on JAX's CPU device: MJX against MuJoCo on the CPU from the same states and
controls (a standing and a moving clip, with domain randomization and pushes), resets, DLPack, and one
training iteration on ``sim_backend="mjx"``.

Every MJX sim here has the same model and 4 worlds, so the step and reset programs compile once per
session (the compile-heavy tests are marked slow; they run in CI).

Tolerances: MJX runs in float32 and caps the solver at 6 Newton / 8 line-search iterations (the most the
CPU solver used on these motions); MuJoCo runs in float64. Measured on JAX's CPU device: after 1 s of
the standing clip joint angles agree to 5e-7 rad and velocities to 1.3e-5 rad/s; after 0.2 s of the kick
(randomized worlds, delays, a push) to 1.0e-6 rad and 5.4e-5 rad/s. The tests allow 1e-4 and 2e-3.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from rpgkit.assets import STAND_CLIP, asset
from rpgkit.errors import RpgkitError
from rpgkit.motionlib import MotionLib
from rpgkit.motionlib.ground import grounded_library
from rpgkit.robot import load_robot
from rpgkit.sim import DomainRandConfig, MujocoCpuSim, as_tensor, make_sim

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
N = 4  # worlds of every MJX sim in the suite (one compiled program)
DEVICE = os.environ.get("RPGKIT_MJX_DEVICE", "cpu")  # benchmarks/gpu_check.sh runs these on cuda
Q_TOL, V_TOL = 1e-4, 2e-3  # rad (m), rad/s (m/s): ~100x the differences measured on JAX's CPU device


@pytest.fixture(scope="module")
def mjx():
    """The MJX backend module; missing JAX fails under CI (``make test`` installs the [mjx] extra)."""
    try:
        from rpgkit.sim import mjx_backend

        mjx_backend.import_mjx()
    except RpgkitError as e:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(str(e))
        pytest.skip(str(e))
    return mjx_backend


@pytest.fixture(scope="module")
def robot():
    # The TrainConfig defaults (gains, pose, capsules): the training test reuses the compiled programs.
    return load_robot("g1_23dof", gains="pbhc", default_pose="pbhc", self_collision=True)


def _pair(mjx, robot, randomization=None, seed=0):
    cpu = MujocoCpuSim(robot, N, num_threads=1, randomization=randomization, seed=seed)
    gpu = mjx.MjxSim(robot, N, randomization=randomization, seed=seed, device=DEVICE)
    return cpu, gpu


def _start(sims, lib: MotionLib, times: np.ndarray):
    """Put both sims into the reference states of clip 0 at ``times`` (N,), as the env's resets do."""
    ids = torch.zeros(N, dtype=torch.long)
    s = lib.query(ids, torch.as_tensor(times, dtype=torch.float32))
    from rpgkit.tracking.rotations import quat_rotate_inverse

    ang_body = quat_rotate_inverse(s.root_quat, s.root_ang_vel)
    pos = s.root_pos.clone()
    pos[:, 2] += 0.01
    args = [x.double().numpy() for x in (pos, s.root_quat, s.root_lin_vel, ang_body, s.joint_pos, s.joint_vel)]
    for sim in sims:
        sim.set_state(np.arange(N), *args)


def _targets(lib: MotionLib, times: np.ndarray) -> np.ndarray:
    return lib.query(torch.zeros(N, dtype=torch.long), torch.as_tensor(times, dtype=torch.float32)).joint_pos.numpy()


def _compare(cpu, gpu, q_tol: float, v_tol: float) -> dict[str, float]:
    """Max |difference| of the state; asserts the root and joint positions/velocities."""
    err = {}
    for name, tol in (("root_pos", q_tol), ("joint_pos", q_tol), ("root_lin_vel", v_tol), ("joint_vel", v_tol)):
        a, b = np.asarray(getattr(gpu, name), dtype=np.float64), getattr(cpu, name)
        err[name] = float(np.abs(a - b).max())
        assert err[name] < tol, (name, err[name], tol)
    return err


def test_make_sim_names_the_valid_backends(robot):
    with pytest.raises(RpgkitError, match=r"valid backends: \['cpu', 'mjx'\]"):
        make_sim("warp", robot, 2)
    assert isinstance(make_sim("cpu", robot, 2, num_threads=1), MujocoCpuSim)


def test_as_tensor_shares_jax_memory(mjx):
    import jax.numpy as jnp

    x = jnp.arange(12.0, dtype=jnp.float32).reshape(3, 4)
    t = as_tensor(x, "cpu")
    assert t.data_ptr() == x.unsafe_buffer_pointer()  # a view, not a copy
    np.testing.assert_array_equal(t.numpy(), np.asarray(x))
    b = as_tensor(x > 5, "cpu", dtype=None)
    assert b.dtype == torch.bool and int(b.sum()) == 6


@pytest.mark.slow
def test_standing_clip_matches_mujoco_cpu(mjx, robot):
    with asset(STAND_CLIP) as path:  # the packaged standing clip
        lib = grounded_library(MotionLib.load(path, robot="g1_23dof"))
    cpu, gpu = _pair(mjx, robot)
    times = np.array([0.0, 0.5, 1.0, 1.5]) % float(lib.lengths[0])
    _start((cpu, gpu), lib, times)
    # Right after the reset: the tracked points and the torque -kd qdot agree (contacts come with the step).
    np.testing.assert_allclose(np.asarray(gpu.body_pos), cpu.body_pos, atol=1e-5)
    np.testing.assert_allclose(np.asarray(gpu.joint_torque), cpu.joint_torque, atol=1e-3)
    assert not np.asarray(gpu.foot_contact).any()  # documented: zero until the next step
    dt = cpu.control_dt
    for k in range(50):  # 1 s, the clip's own joint angles as PD targets
        u = _targets(lib, times + (k + 1) * dt)
        cpu.step(u)
        gpu.step(torch.as_tensor(u, dtype=torch.float32))  # torch input crosses by DLPack
    err = _compare(cpu, gpu, q_tol=Q_TOL, v_tol=V_TOL)
    # Contacts: both feet down, the same ground reaction force and motor torques, no capsule touching.
    assert np.asarray(gpu.foot_contact).all() and cpu.foot_contact.all()
    f_gpu, t_gpu = np.asarray(gpu.foot_force, dtype=np.float64), np.asarray(gpu.joint_torque, dtype=np.float64)
    err["foot_force"] = float(np.abs(f_gpu - cpu.foot_force).max())
    err["joint_torque"] = float(np.abs(t_gpu - cpu.joint_torque).max())
    err["body_pos"] = float(np.abs(np.asarray(gpu.body_pos, dtype=np.float64) - cpu.body_pos).max())
    print("standing clip, 1 s:", err)
    assert err["foot_force"] < 1.0 and err["joint_torque"] < 0.05 and err["body_pos"] < Q_TOL
    assert f_gpu[:, :, 2].min() > 50  # N: the robot stands on both feet
    assert not np.asarray(gpu.collision).any() and not cpu.collision.any()


@pytest.mark.slow
def test_kick_with_randomization_and_push_matches_mujoco_cpu(mjx, robot, rpgkit_data):
    lib = grounded_library(MotionLib.load(rpgkit_data / "pbhc" / "Side_kick.pkl", robot="g1_23dof"))
    dr = DomainRandConfig(ctrl_delay_substeps=(0, 3))
    cpu, gpu = _pair(mjx, robot, randomization=dr, seed=7)
    # The same draws on both backends (same generator, same seed).
    np.testing.assert_array_equal(gpu.params.mass_scale, cpu.params.mass_scale)
    assert len(set(gpu.params.ctrl_delay.tolist())) > 1
    length = float(lib.lengths[0])
    times = np.array([0.2, 0.35, 0.5, 0.65]) * length
    _start((cpu, gpu), lib, times)
    dt = cpu.control_dt
    for k in range(10):  # 0.2 s of the kick's fastest part
        u = _targets(lib, times + (k + 1) * dt)
        cpu.step(u)
        gpu.step(u)
        if k == 4:
            kick = np.array([[0.3, -0.2, 0.0], [0.0, 0.4, 0.0]])
            cpu.push(np.array([1, 3]), kick)
            gpu.push(np.array([1, 3]), kick)
            np.testing.assert_allclose(np.asarray(gpu.root_lin_vel), cpu.root_lin_vel, atol=2e-2)
    err = _compare(cpu, gpu, q_tol=Q_TOL, v_tol=V_TOL)
    print("kick, 0.2 s:", err)
    assert err["joint_pos"] > 0  # two engines, not one run twice
    # The motion is real: the reference moved the joints by far more than the tolerance.
    assert np.abs(cpu.joint_pos - _targets(lib, times)).max() > 0.1


@pytest.mark.slow
def test_set_state_touches_only_chosen_worlds_and_contacts_agree(mjx, robot):
    cpu, gpu = _pair(mjx, robot)
    for sim in (cpu, gpu):
        for _ in range(5):  # 0.1 s: the feet come down onto the floor
            sim.step(np.tile(robot.default_joint_pos, (N, 1)))
    before = {k: np.asarray(v) for k, v in gpu.get_state(np.arange(N)).items()}
    torque_before = np.asarray(gpu.joint_torque)
    jp = np.tile(robot.default_joint_pos, (2, 1)) + 0.1
    state = (
        np.array([[1.0, 2.0, 0.9], [0.0, 0.0, 0.45]]),  # world 3 sunk into the floor up to the knees
        np.array([[0.0, 0.0, 0.0, 2.0], [1.0, 0.0, 0.0, 0.0]]),  # a yaw of pi, not normalised
        np.zeros((2, 3)),
        np.array([[0.0, 0.0, 0.5], [0, 0, 0]]),
        jp,
        np.zeros((2, 23)),
    )
    for sim in (cpu, gpu):
        sim.set_state(np.array([1, 3]), *state)
    after = gpu.get_state(np.arange(N))
    for k, v in before.items():
        np.testing.assert_array_equal(after[k][[0, 2]], v[[0, 2]])
    np.testing.assert_array_equal(np.asarray(gpu.joint_torque)[[0, 2]], torque_before[[0, 2]])
    for k, v in cpu.get_state(np.array([1, 3])).items():  # the reset worlds hold exactly what was set
        np.testing.assert_allclose(after[k][[1, 3]], v, atol=1e-6, err_msg=k)
    np.testing.assert_allclose(after["root_quat"][1], [0, 0, 0, 1.0], atol=1e-6)
    np.testing.assert_allclose(np.asarray(gpu.body_pos)[[1, 3]], cpu.body_pos[[1, 3]], atol=1e-5)  # points moved too
    for sim in (cpu, gpu):
        sim.step(np.tile(robot.default_joint_pos, (N, 1)))
    # World 1's feet are in the air, world 3's knee capsules hit the floor; both engines see the same.
    np.testing.assert_array_equal(np.asarray(gpu.foot_contact), cpu.foot_contact)
    np.testing.assert_array_equal(np.asarray(gpu.collision), cpu.collision)
    assert cpu.collision.tolist() == [False, False, False, True]
    assert not cpu.foot_contact[1].any() and cpu.foot_contact[3].all()
    with pytest.raises(RpgkitError, match=r"joint_targets must be \(4, 23\)"):
        gpu.step(np.zeros((3, 23)))


@pytest.mark.slow
def test_one_training_iteration_on_mjx(mjx, tmp_path):
    import dataclasses

    import yaml
    from _train_helpers import SAMPLE, tiny_cfg

    from rpgkit.train.runner import train_experts

    base = tiny_cfg()
    cfg = base.replace(num_envs=N, sim_backend="mjx", env=dataclasses.replace(base.env, self_collision=True))
    runner = train_experts(SAMPLE, tmp_path / "run", cfg, log=False)
    assert type(runner.env.sim).__name__ == "MjxSim"
    assert runner.iteration == 1 and runner.env_steps == cfg.ppo.num_steps_per_env * N
    assert (tmp_path / "run/experts/punch/latest.pt").is_file()
    rows = (tmp_path / "run/metrics.csv").read_text().splitlines()
    assert len(rows) == 2 and "nan" not in rows[1].split(",")[rows[0].split(",").index("mean_reward")]
    stored = yaml.safe_load((tmp_path / "run/config.yaml").read_text())
    assert stored["config"]["sim_backend"] == "mjx"
