"""Policy loading, the sim2sim evaluator, the paper's metrics and tables (and, later, deployment)."""

from rpgkit.deploy.asap import AsapObsConventions, AsapObservation, AsapTrackingPolicy
from rpgkit.deploy.evaluate import Evaluation, Method, Skill, evaluate, load_skills, parse_method, run_eval
from rpgkit.deploy.policy import (
    ControlSpec,
    Policy,
    PolicyInput,
    PolicyOutput,
    ReferenceHoldPolicy,
    SwitchingPolicy,
    ZeroActionPolicy,
    load_policy,
)
from rpgkit.deploy.reference import ReferenceClip, ReferenceState, load_reference
from rpgkit.deploy.sim2sim import Rollout, Schedule, Sim2SimConfig, Sim2SimRunner

__all__ = [
    "AsapObsConventions",
    "AsapObservation",
    "AsapTrackingPolicy",
    "ControlSpec",
    "Evaluation",
    "Method",
    "Policy",
    "PolicyInput",
    "PolicyOutput",
    "ReferenceClip",
    "ReferenceHoldPolicy",
    "ReferenceState",
    "Rollout",
    "Schedule",
    "Sim2SimConfig",
    "Sim2SimRunner",
    "Skill",
    "SwitchingPolicy",
    "ZeroActionPolicy",
    "evaluate",
    "load_policy",
    "load_reference",
    "load_skills",
    "parse_method",
    "run_eval",
]
