"""Choosing a ``BatchSim`` backend by name (``TrainConfig.sim_backend``, ``--sim``).

``cpu``: ``MujocoCpuSim`` (MuJoCo, a thread pool; the default). ``mjx``: ``MjxSim`` (MJX on JAX's
device for ``device``; needs the ``[mjx]`` extra). A MuJoCo Warp backend would be one more entry here.
"""

from __future__ import annotations

from rpgkit.errors import RpgkitError
from rpgkit.robot import Robot
from rpgkit.sim.batch import BatchSim, MujocoCpuSim
from rpgkit.sim.randomization import DomainRandConfig

SIM_BACKENDS = ("cpu", "mjx")


def make_sim(
    backend: str,
    robot: Robot,
    num_worlds: int,
    *,
    decimation: int = 4,
    randomization: DomainRandConfig | None = None,
    seed: int = 0,
    num_threads: int | None = None,
    device: str | None = None,
) -> BatchSim:
    """A ``BatchSim`` of ``backend`` for N worlds. ``num_threads`` is for ``cpu``; ``device`` (torch-style:
    ``cpu``, ``cuda``, ``cuda:K``) places ``mjx`` on that device."""
    if backend == "cpu":
        return MujocoCpuSim(
            robot, num_worlds, decimation=decimation, num_threads=num_threads, randomization=randomization, seed=seed
        )
    if backend == "mjx":
        from rpgkit.sim.mjx_backend import MjxSim

        return MjxSim(robot, num_worlds, decimation=decimation, randomization=randomization, seed=seed, device=device)
    raise RpgkitError(f"sim_backend: unknown backend {backend!r}; valid backends: {list(SIM_BACKENDS)}")
