"""Pinocchio model of the G1, and conversions between MuJoCo and Pinocchio configurations."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rpgkit.robot import g1
from rpgkit.robot.model import Robot, g1_urdf_path


@dataclass(frozen=True)
class PinocchioG1:
    """A Pinocchio model with a free-flyer root and the robot's joints.

    ``q_index[i]`` is the Pinocchio ``q`` index of the robot's ``i``-th policy joint; Pinocchio's root
    quaternion is **xyzw** (MuJoCo's is wxyz): use :meth:`q_from_mujoco` to convert.
    """

    model: pin.Model
    q_index: np.ndarray  # (J,)
    v_index: np.ndarray  # (J,)
    frame_ids: dict[str, int]  # body / tracked point name -> frame id

    def q_from_mujoco(self, qpos: np.ndarray) -> np.ndarray:
        """MuJoCo qpos (root pos, quat wxyz, joints in policy order) -> Pinocchio q."""
        q = pin.neutral(self.model)
        q[:3] = qpos[:3]
        q[3:7] = qpos[[4, 5, 6, 3]]  # wxyz -> xyzw
        q[self.q_index] = qpos[7:]
        return q

    def tracked_point_positions(self, q: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
        """World positions (len(names), 3) of bodies or extended points for one configuration."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return np.stack([data.oMf[self.frame_ids[n]].translation for n in names])


def build_pinocchio_model(robot: Robot) -> PinocchioG1:
    urdf = str(g1_urdf_path())
    full = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
    if robot.variant == "g1_23dof":
        lock = [full.getJointId(n) for n in g1.WRIST_JOINT_NAMES]
        model = pin.buildReducedModel(full, lock, pin.neutral(full))
    else:
        model = full
    q_index, v_index = [], []
    for name in robot.joint_names:
        jid = model.getJointId(name)
        q_index.append(model.joints[jid].idx_q)
        v_index.append(model.joints[jid].idx_v)
    frame_ids = {}
    for name in robot.body_names:
        frame_ids[name] = model.getFrameId(name, pin.FrameType.BODY)
    for name, (parent, offset) in g1.EXTENDED_BODIES.items():
        pf = model.frames[frame_ids[parent]]
        placement = pf.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
        frame_ids[name] = model.addFrame(pin.Frame(name, pf.parentJoint, placement, pin.FrameType.OP_FRAME))
    return PinocchioG1(model=model, q_index=np.array(q_index), v_index=np.array(v_index), frame_ids=frame_ids)
