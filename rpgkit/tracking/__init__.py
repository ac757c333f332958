"""What training, evaluation and deployment share about tracking a reference: the robot-state record,
the observation terms and their layouts (actor 715 / critic 836), reference clips and frames, rotations."""

from rpgkit.tracking.frames import align_motion_state, anchor_offsets, reference_frames
from rpgkit.tracking.observations import (
    ActorObsBuilder,
    CriticObsBuilder,
    ObsConfig,
    RobotState,
    actor_layout,
    critic_layout,
)
from rpgkit.tracking.reference import ReferenceClip, ReferenceState, load_reference

__all__ = [
    "ActorObsBuilder",
    "CriticObsBuilder",
    "ObsConfig",
    "ReferenceClip",
    "ReferenceState",
    "RobotState",
    "actor_layout",
    "align_motion_state",
    "anchor_offsets",
    "critic_layout",
    "load_reference",
    "reference_frames",
]
