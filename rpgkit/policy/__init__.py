"""Policies outside the training loop: the interface (ControlSpec, PolicyInput/Output, Policy), the expert
and gating networks, checkpoint / bundle / ONNX formats, the ASAP and locomotion adapters, and the one
``load_policy``."""

from rpgkit.policy.asap import AsapObsConventions, AsapObservation, AsapTrackingPolicy
from rpgkit.policy.checkpoint import ExpertPolicy, load_expert, load_experts
from rpgkit.policy.gating import GatedPolicy, GatingNetwork, load_gated_bundle, mix_expert_actions
from rpgkit.policy.interface import (
    ControlSpec,
    Policy,
    PolicyInput,
    PolicyOutput,
    ReferenceHoldPolicy,
    SwitchingPolicy,
    ZeroActionPolicy,
)
from rpgkit.policy.loader import load_policy
from rpgkit.policy.onnx import OnnxPolicy, PolicyMetadata, export_onnx, read_onnx_metadata
from rpgkit.policy.tracking_policy import TrackingPolicy, load_tracking_policy

__all__ = [
    "AsapObsConventions",
    "AsapObservation",
    "AsapTrackingPolicy",
    "ControlSpec",
    "ExpertPolicy",
    "GatedPolicy",
    "GatingNetwork",
    "OnnxPolicy",
    "Policy",
    "PolicyInput",
    "PolicyMetadata",
    "PolicyOutput",
    "ReferenceHoldPolicy",
    "SwitchingPolicy",
    "TrackingPolicy",
    "ZeroActionPolicy",
    "export_onnx",
    "load_expert",
    "load_experts",
    "load_gated_bundle",
    "load_policy",
    "load_tracking_policy",
    "mix_expert_actions",
    "read_onnx_metadata",
]
