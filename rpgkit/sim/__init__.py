"""MuJoCo simulation of the G1: batched worlds for training (``BatchSim``: CPU threads ``cpu`` or MJX
``mjx``, chosen by ``make_sim``) and one PD-driven world for evaluation and deployment (``PdWorld``)."""

from rpgkit.sim.backends import SIM_BACKENDS, make_sim
from rpgkit.sim.batch import BatchSim, MujocoCpuSim
from rpgkit.sim.model import SimLayout, build_sim_model
from rpgkit.sim.pd_world import PdWorld
from rpgkit.sim.randomization import MASS_RANDOMIZED_LINKS, DomainRandConfig, WorldParams
from rpgkit.sim.tensors import as_numpy, as_tensor

__all__ = [
    "MASS_RANDOMIZED_LINKS",
    "SIM_BACKENDS",
    "BatchSim",
    "DomainRandConfig",
    "MujocoCpuSim",
    "PdWorld",
    "SimLayout",
    "WorldParams",
    "as_numpy",
    "as_tensor",
    "build_sim_model",
    "make_sim",
]
