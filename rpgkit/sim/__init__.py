"""Batched MuJoCo simulation of the G1 (CPU threads now; a GPU backend later behind ``BatchSim``)."""

from rpgkit.sim.batch import BatchSim, MujocoCpuSim
from rpgkit.sim.model import SimLayout, build_sim_model
from rpgkit.sim.randomization import MASS_RANDOMIZED_LINKS, DomainRandConfig, WorldParams

__all__ = [
    "MASS_RANDOMIZED_LINKS",
    "BatchSim",
    "DomainRandConfig",
    "MujocoCpuSim",
    "SimLayout",
    "WorldParams",
    "build_sim_model",
]
