"""MuJoCo simulation of the G1: batched worlds for training (``BatchSim``; CPU threads now, a GPU backend
later) and one PD-driven world for evaluation and deployment (``PdWorld``)."""

from rpgkit.sim.batch import BatchSim, MujocoCpuSim
from rpgkit.sim.model import SimLayout, build_sim_model
from rpgkit.sim.pd_world import PdWorld
from rpgkit.sim.randomization import MASS_RANDOMIZED_LINKS, DomainRandConfig, WorldParams

__all__ = [
    "MASS_RANDOMIZED_LINKS",
    "BatchSim",
    "DomainRandConfig",
    "MujocoCpuSim",
    "PdWorld",
    "SimLayout",
    "WorldParams",
    "build_sim_model",
]
