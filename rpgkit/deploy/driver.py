"""One driver loop for the control pipeline over a plant: a simulated G1 (:class:`SimPlant`, on
``rpgkit.sim.PdWorld``) or the real one behind the Unitree bridge (:class:`RobotPlant`).

Per control step (50 Hz) :func:`drive` polls the command source, measures the plant, steps the
pipeline and hands its PD target to the plant, which holds it for one control period (the world's PD
substeps, or the bridge's low-level steps). A plant answers with what the pipeline must react to: the
simulated robot fell and was put back on its feet (the pipeline starts over), or the bridge faulted
(the pipeline goes to damping). ``rpgkit deploy sim`` is :func:`run_sim`, ``rpgkit deploy robot`` is
:func:`run_robot`.
"""

from __future__ import annotations

import enum
import os
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from rpgkit.atomic import PendingFile
from rpgkit.deploy.bridge import BridgeMode, RobotBridge
from rpgkit.deploy.commands import CommandSource, ControlCommand
from rpgkit.deploy.pipeline import ControlPipeline, Mode, PipelineStep, SwitchEvent
from rpgkit.errors import RpgkitError
from rpgkit.robot import RobotMeasurement
from rpgkit.sim import PdWorld


class PlantEvent(enum.Enum):
    NONE = "none"
    RESTARTED = "restarted"  # the robot fell and was put back on its feet: the pipeline starts over
    FAULTED = "faulted"  # the plant no longer follows targets (bridge damping / e-stop)
    CLOSED = "closed"  # the plant ended the session (viewer window closed)


class Plant(Protocol):
    def measure(self, cmd: ControlCommand) -> RobotMeasurement | None:
        """The robot's state now (None before the first state arrives); ``cmd`` for e-stop handling."""
        ...

    def apply(self, now: float, out: PipelineStep | None, meas: RobotMeasurement | None) -> PlantEvent:
        """Hold ``out`` (None: no new target) for one control period starting at session time ``now``."""
        ...

    def close(self, ok: bool) -> None:
        """End the session (``ok``: it ran to its end; else an error stopped it)."""
        ...


def drive(pipeline: ControlPipeline, plant: Plant, source: CommandSource, *, duration: float | None = None,
          on_step: Callable[[float], None] | None = None) -> int:
    """Run ``pipeline`` on ``plant`` from ``source`` until it says quit (or ``duration`` s); returns the steps run.

    The source and the plant are closed at the end, also on error (``plant.close(ok=False)``).
    """
    cdt = pipeline.config.control_dt
    step, ok = 0, False
    try:
        while True:
            now = step * cdt
            cmd = source.poll(now)
            if cmd.quit or (duration is not None and now >= duration):
                break
            meas = plant.measure(cmd)
            out = pipeline.step(now, cmd, meas) if meas is not None else None
            event = plant.apply(now, out, meas)
            if event is PlantEvent.CLOSED:
                break
            if event is PlantEvent.RESTARTED:
                pipeline.reset(clear_events=False)
            elif event is PlantEvent.FAULTED and meas is not None and pipeline.mode is not Mode.DAMPING:
                pipeline.step(now, ControlCommand(estop=True), meas)
            if on_step is not None:
                on_step(now)
            step += 1
        ok = True
    finally:
        source.close()
        plant.close(ok)
    return step


# ------------------------------------------------------------------------------------------------
# MuJoCo
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimConfig:
    """The MuJoCo side of ``rpgkit deploy sim``.

    Attributes:
        variant: simulated robot.
        sim_dt: physics step [s]; the PD loop runs at this rate (0.002 = 500 Hz, as PBHC's sim2sim).
        fall_height: a fall is the pelvis below this [m] ...
        fall_tilt: ... or the horizontal projected gravity above this (0.8 ~ 53 deg).
        reset_on_fall: put the robot back on its feet after a fall (counted) and go on.
        video_fps: frames per second of the offscreen video (rounded to a divisor of the control rate).
        width, height: video size [px].
        realtime: pace the loop to wall-clock time (viewer mode).
    """

    variant: str = "g1_23dof"
    sim_dt: float = 0.002
    fall_height: float = 0.35
    fall_tilt: float = 0.8
    reset_on_fall: bool = True
    video_fps: int = 25
    width: int = 640
    height: int = 480
    realtime: bool = False

    def world(self) -> PdWorld:
        return PdWorld(variant=self.variant, sim_dt=self.sim_dt, fall_tilt=self.fall_tilt,
                       fall_height=self.fall_height)


@dataclass
class SessionReport:
    """What ``rpgkit deploy sim`` measured."""

    duration: float
    falls: list[float]
    events: list[SwitchEvent]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    skills: tuple[str, ...] = ()

    def summary(self) -> dict:
        def ms(x):
            return None if x is None else round(1000 * x, 1)

        return {
            "duration_s": round(self.duration, 3),
            "falls": len(self.falls),
            "fall_times_s": [round(t, 2) for t in self.falls],
            "switches": [
                {
                    "time_s": round(e.time, 3),
                    "from": e.source,
                    "to": e.target,
                    "response_ms": ms(e.response_latency),
                    "settle_ms": ms(e.settle_latency),
                }
                for e in self.events
            ],
        }


class _VideoWriter:
    """Offscreen frames of a world, tracking the pelvis, streamed to an MP4 that appears only when complete."""

    def __init__(self, world: PdWorld, config: SimConfig, path: Path, fps: int) -> None:
        import imageio

        self.world = world
        self.renderer = mujoco.Renderer(world.model, config.height, config.width)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.cam.trackbodyid = world.idx.body[0] if len(world.idx.body) else 1
        self.cam.distance, self.cam.elevation, self.cam.azimuth = 3.0, -15.0, 135.0
        self.file = PendingFile(path)
        self.writer = imageio.get_writer(str(self.file.tmp), fps=fps, macro_block_size=1)

    def frame(self, label: str) -> None:
        import cv2

        self.renderer.update_scene(self.world.data, self.cam)
        img = np.ascontiguousarray(self.renderer.render())
        cv2.putText(img, label, (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
        self.writer.append_data(img)

    def close(self, ok: bool) -> None:
        self.writer.close()
        self.renderer.close()
        self.file.commit() if ok else self.file.discard()


_RECORDED = ("time", "mode", "skill", "joint_target", "joint_pos", "root_pos", "torque", "gate_weights",
             "ref_joint_pos")


class SimPlant:
    """A :class:`~rpgkit.sim.PdWorld` as the pipeline's plant: records every step, counts (and recovers from)
    falls, optionally writes a video and shows MuJoCo's passive viewer paced to real time."""

    def __init__(self, world: PdWorld, config: SimConfig, control_dt: float, default_joint_pos: np.ndarray, *,
                 video: str | os.PathLike | None = None, viewer: bool = False) -> None:
        self.world, self.config, self.control_dt = world, config, control_dt
        self.default_joint_pos = default_joint_pos
        self._substeps = max(1, round(control_dt / config.sim_dt))
        self._frame_every = max(1, round(1.0 / (config.video_fps * control_dt)))
        self.world.reset(default_joint_pos)
        self.rec: dict[str, list] = {k: [] for k in _RECORDED}
        self.falls: list[float] = []
        self._fallen_now = False
        self._step = 0
        self._writer = None
        if video:
            self._writer = _VideoWriter(self.world, config, Path(video), round(1 / (self._frame_every * control_dt)))
        self._viewer = None
        if viewer:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.world.model, self.world.data)
        self._wall0 = _time.perf_counter()

    def measure(self, cmd: ControlCommand) -> RobotMeasurement:
        return self.world.measure()

    def apply(self, now: float, out: PipelineStep | None, meas: RobotMeasurement | None) -> PlantEvent:
        tau = self.world.step_pd(out.joint_target, out.kp, out.kd, self._substeps)
        for k, v in (("time", now), ("mode", out.mode.value), ("skill", out.skill or ""),
                     ("joint_target", out.joint_target), ("joint_pos", meas.joint_pos), ("root_pos", meas.root_pos),
                     ("torque", tau), ("gate_weights", out.gate_weights), ("ref_joint_pos", out.reference_joint_pos)):
            self.rec[k].append(v)
        if self._writer is not None and self._step % self._frame_every == 0:
            label = f"{now:5.2f}s  {out.mode.value}" + (f": {out.skill}" if out.skill else "")
            self._writer.frame(label + ("  FALL" if self._fallen_now else ""))
        event = PlantEvent.NONE
        if self.world.fallen():
            if not self._fallen_now:
                self.falls.append(now + self.control_dt)
            self._fallen_now = True
            if self.config.reset_on_fall:
                self.world.reset(self.default_joint_pos)
                self._fallen_now = False
                event = PlantEvent.RESTARTED
        else:
            self._fallen_now = False
        if self._viewer is not None:
            if not self._viewer.is_running():
                return PlantEvent.CLOSED
            self._viewer.sync()
        if self.config.realtime or self._viewer is not None:
            lag = (self._step + 1) * self.control_dt - (_time.perf_counter() - self._wall0)
            if lag > 0:
                _time.sleep(lag)
        self._step += 1
        return event

    def close(self, ok: bool) -> None:
        """Finish the video (kept only when ``ok``) and close the viewer."""
        if self._writer is not None:
            self._writer.close(ok)
        if self._viewer is not None:
            self._viewer.close()

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for k, v in self.rec.items():
            if k in ("gate_weights", "ref_joint_pos"):  # only some steps have them: NaN elsewhere
                width = next((len(x) for x in v if x is not None), None)
                if width is not None:
                    out[k] = np.asarray([np.full(width, np.nan) if x is None else x for x in v])
                continue
            out[k] = np.asarray(v)
        return out


def run_sim(
    pipeline: ControlPipeline,
    source: CommandSource,
    config: SimConfig = SimConfig(),
    *,
    duration: float | None = None,
    video: str | os.PathLike | None = None,
    viewer: bool = False,
    progress=None,
) -> SessionReport:
    """Drive ``pipeline`` in MuJoCo from ``source`` until it says quit (or ``duration`` s).

    Records per control step: time, mode, skill, joint targets/positions, root position, torques,
    gate weights. ``video`` writes an offscreen MP4 (atomically); ``viewer`` opens MuJoCo's passive
    viewer (needs a display) and paces the loop to real time.
    """
    world = config.world()
    if tuple(world.robot.joint_names) != pipeline.joint_names:
        raise RpgkitError(f"the pipeline's joint order differs from the simulated {config.variant}")
    cdt = pipeline.config.control_dt
    plant = SimPlant(world, config, cdt, pipeline.locomotion.control.default_joint_pos, video=video, viewer=viewer)
    pipeline.reset()
    steps = drive(pipeline, plant, source, duration=duration, on_step=progress)
    return SessionReport(steps * cdt, plant.falls, list(pipeline.events), plant.arrays(), pipeline.skills.names)


# ------------------------------------------------------------------------------------------------
# The real robot
# ------------------------------------------------------------------------------------------------


class RobotPlant:
    """The G1 behind a :class:`~rpgkit.deploy.bridge.RobotBridge`: ``substeps`` bridge steps (safety checks and
    one published command each) per control period, paced by ``clock``/``sleep``; counts the bridge modes seen."""

    def __init__(self, bridge: RobotBridge, control_dt: float, substeps: int = 10, clock=None, sleep=None) -> None:
        self.bridge, self.control_dt, self.substeps = bridge, control_dt, substeps
        self.clock = clock or _time.monotonic
        self.sleep = sleep or _time.sleep
        self.seen: dict[str, int] = {}
        self._t0 = self.clock()

    def measure(self, cmd: ControlCommand) -> RobotMeasurement | None:
        meas = self.bridge.state()
        if cmd.estop:
            self.bridge.estop("e-stop command")
        return meas

    def apply(self, now: float, out: PipelineStep | None, meas: RobotMeasurement | None) -> PlantEvent:
        if out is not None:
            self.bridge.command(out.joint_target, out.kp, out.kd)
        for k in range(self.substeps):
            status = self.bridge.step()
            self.seen[status.mode.value] = self.seen.get(status.mode.value, 0) + 1
            wait = self._t0 + now + (k + 1) * self.control_dt / self.substeps - self.clock()
            if wait > 0:
                self.sleep(wait)
        return PlantEvent.FAULTED if self.bridge.mode in (BridgeMode.DAMPING, BridgeMode.ESTOP) else PlantEvent.NONE

    def close(self, ok: bool) -> None:
        self.bridge.dds.publish_lowcmd(self.bridge.damping_command())  # leave the robot in damping
        self.bridge.dds.close()


def run_robot(
    pipeline, bridge, source, *, duration: float | None = None, substeps: int = 10, clock=None, sleep=None, on_step=None
) -> dict:
    """Drive the real (or dry-run) robot: the pipeline at its control rate, ``substeps`` bridge steps per
    control step, paced by ``clock``/``sleep``.

    An e-stop command latches the bridge's e-stop; a bridge fault stops the pipeline's skills too
    (damping). Returns counts of the bridge modes seen.
    """
    plant = RobotPlant(bridge, pipeline.config.control_dt, substeps, clock, sleep)
    step_hook = None if on_step is None else (lambda now: on_step(now, bridge.mode))
    drive(pipeline, plant, source, duration=duration, on_step=step_hook)
    return plant.seen
