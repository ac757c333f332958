"""Deployment: the game-like control pipeline (locomotion <-> skills on button hold), one driver loop over a
simulated or real robot, the Unitree bridge, command sources, and the ONNX export of trained runs."""

from rpgkit.deploy.pipeline import ControlPipeline, Mode, PipelineConfig, PipelineStep, SkillEntry, SkillLibrary

__all__ = ["ControlPipeline", "Mode", "PipelineConfig", "PipelineStep", "SkillEntry", "SkillLibrary"]
