"""``rpgkit eval``: the sim2sim runner (its own PD loop and rate), the paper's metrics and Tables I-III,
the success rule, the ``--perturb`` preset, parallel trials, plots and videos."""

from rpgkit.eval.evaluate import Evaluation, Method, Skill, evaluate, load_skills, parse_method, run_eval
from rpgkit.eval.metrics import SuccessRule
from rpgkit.eval.perturb import Perturbation, PerturbConfig
from rpgkit.eval.sim2sim import Rollout, Schedule, Sim2SimConfig, Sim2SimRunner

__all__ = [
    "Evaluation",
    "Method",
    "PerturbConfig",
    "Perturbation",
    "Rollout",
    "Schedule",
    "Sim2SimConfig",
    "Sim2SimRunner",
    "Skill",
    "SuccessRule",
    "evaluate",
    "load_skills",
    "parse_method",
    "run_eval",
]
