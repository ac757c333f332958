"""``rpgkit eval``: the sim2sim runner (its own PD loop and rate), the paper's metrics and Tables I-III,
plots and videos."""

from rpgkit.eval.evaluate import Evaluation, Method, Skill, evaluate, load_skills, parse_method, run_eval
from rpgkit.eval.sim2sim import Rollout, Schedule, Sim2SimConfig, Sim2SimRunner

__all__ = [
    "Evaluation",
    "Method",
    "Rollout",
    "Schedule",
    "Sim2SimConfig",
    "Sim2SimRunner",
    "Skill",
    "evaluate",
    "load_skills",
    "parse_method",
    "run_eval",
]
