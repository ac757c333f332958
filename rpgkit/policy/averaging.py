"""Checkpoint averaging: one expert whose actor weights are the mean of several checkpoints of one run.

Late in a phase, PPO's checkpoints 100 iterations apart differ by 0.1-0.2 in Table II success, far more
than the evaluation's standard error (docs/training.md, "Phase 9"): the actor wanders around a good
region instead of settling in it. The mean of the weights along that path (stochastic weight averaging,
Izmailov et al. 2018) sits nearer the middle of the region than any one checkpoint, as long as the
checkpoints are one fine-tuning run (same start, small learning rate), so their weights stay linearly
connected. The observation normalizer is averaged the same way (mean and variance; by then it moves
by parts per thousand).

The result is a slim expert checkpoint (no critic, no optimizer: :data:`TRAINING_ONLY_FIELDS`) that
``load_expert`` and everything above it read like any other, with ``averaged_iterations`` recording
its sources.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import torch

from rpgkit.errors import RpgkitError
from rpgkit.policy.checkpoint import TRAINING_ONLY_FIELDS, load_expert_checkpoint

# Fields that must agree for two checkpoints to be the same network on the same task.
_MUST_MATCH = ("skill", "joint_names", "obs_layout", "actor_hidden_dims", "activation", "kp", "kd", "action_scale",
               "default_joint_pos")
_MODEL_FILE = re.compile(r"model_(\d+)\.pt$")


def run_checkpoints(expert_dir: str | os.PathLike, first: int, last: int, every: int = 1) -> list[Path]:
    """The ``model_<it>.pt`` files of one expert folder with ``first <= it <= last`` (every ``every``-th
    saved one), oldest first. Raises when none is there, naming the iterations the folder has."""
    expert_dir = Path(expert_dir)
    if first > last:
        raise RpgkitError(f"checkpoint range {first}..{last} is empty (first > last)")
    if every < 1:
        raise RpgkitError(f"every must be >= 1, got {every}")
    have = sorted((int(m.group(1)), p) for p in expert_dir.glob("model_*.pt") if (m := _MODEL_FILE.search(p.name)))
    chosen = [p for it, p in have if first <= it <= last][::every]
    if not chosen:
        its = [it for it, _ in have]
        span = f"{its[0]}..{its[-1]} ({len(its)} files)" if its else "none"
        raise RpgkitError(f"{expert_dir}: no model_<it>.pt with {first} <= it <= {last}; saved iterations: {span}")
    return chosen


def average_checkpoints(ckpts: Sequence[dict], names: Sequence[str] | None = None) -> dict:
    """The slim checkpoint whose actor (and normalizer) tensors are the element-wise mean of ``ckpts``'.

    Every other field comes from the newest checkpoint (the highest ``iteration``). ``names`` (paths)
    only label errors. Raises when the checkpoints are not one network on one task.
    """
    if not ckpts:
        raise RpgkitError("average_checkpoints: no checkpoints given")
    names = list(names) if names is not None else [f"checkpoint {i}" for i in range(len(ckpts))]
    ref, ref_name = ckpts[0], names[0]
    for ck, name in zip(ckpts[1:], names[1:], strict=True):
        for field in _MUST_MATCH:
            if ck.get(field) != ref.get(field):  # plain lists and dicts in rpgkit's checkpoints
                raise RpgkitError(f"{name}: field {field} differs from {ref_name}'s; only checkpoints of one "
                                  "expert (same skill, robot, observations and network) can be averaged")
        if set(ck["actor_state_dict"]) != set(ref["actor_state_dict"]):
            raise RpgkitError(f"{name}: actor_state_dict keys differ from {ref_name}'s")
    newest = max(ckpts, key=lambda c: int(c.get("iteration", -1)))
    state = {}
    for key, v in ref["actor_state_dict"].items():
        if torch.is_floating_point(v):
            state[key] = torch.stack([ck["actor_state_dict"][key].float() for ck in ckpts]).mean(0).to(v.dtype)
        else:  # the normalizer's sample count
            state[key] = newest["actor_state_dict"][key].clone()
    if "obs_normalizer._var" in state:  # rsl-rl keeps std = sqrt(var) beside var; keep them consistent
        state["obs_normalizer._std"] = state["obs_normalizer._var"].sqrt()
    out = {k: v for k, v in newest.items() if k not in TRAINING_ONLY_FIELDS}
    out["actor_state_dict"] = state
    if newest.get("obs_normalizer") is not None and "obs_normalizer._mean" in state:
        out["obs_normalizer"] = {"mean": state["obs_normalizer._mean"].squeeze(0).clone(),
                                 "std": state["obs_normalizer._std"].squeeze(0).clone()}
    out["averaged_iterations"] = sorted(int(ck.get("iteration", -1)) for ck in ckpts)
    return out


def average_expert_files(paths: Sequence[str | os.PathLike]) -> dict:
    """:func:`average_checkpoints` of the expert checkpoint files ``paths``."""
    return average_checkpoints([load_expert_checkpoint(p) for p in paths], [str(p) for p in paths])


def write_averaged_run(run_dir: str | os.PathLike, out: str | os.PathLike, first: int, last: int,
                       every: int = 1) -> dict[str, list[int]]:
    """Average each expert of the expert run ``run_dir`` over its checkpoints ``first..last`` into ``out``.

    ``out`` becomes a run folder like a committed one: ``experts/<skill>/policy.pt`` (slim) and the run's
    ``config.yaml`` (its motions re-stored relative to ``out``, plus an ``averaged`` entry), so eval,
    deploy and ``train gating --experts`` take it. Everything is read and checked before anything is
    written, and ``out`` appears whole (written beside it, then renamed) or not at all.

    Returns: the averaged iterations, by skill.
    """
    import shutil
    import tempfile

    import yaml

    from rpgkit.policy.checkpoint import atomic_torch_save
    from rpgkit.run_paths import restored_path, stored_path

    run_dir, out = Path(run_dir), Path(out)
    cfg_path = run_dir / "config.yaml"
    if not cfg_path.is_file() or not (run_dir / "experts").is_dir():
        raise RpgkitError(f"--run {run_dir}: not an expert run folder (needs config.yaml and experts/)")
    if out.exists():
        raise RpgkitError(f"--out {out} already exists; choose a new folder (an output never replaces a run)")
    doc = yaml.safe_load(cfg_path.read_text()) or {}
    skills = doc.get("skills") or sorted(p.name for p in (run_dir / "experts").iterdir() if p.is_dir())
    if not skills:
        raise RpgkitError(f"--run {run_dir}: experts/ holds no expert folder")
    averaged = {s: average_expert_files(run_checkpoints(run_dir / "experts" / s, first, last, every)) for s in skills}
    if doc.get("motions"):
        doc["motions"] = restored_path(doc["motions"], run_dir, out)
    its = {s: ck["averaged_iterations"] for s, ck in averaged.items()}
    same = all(v == next(iter(its.values())) for v in its.values())
    doc["averaged"] = {"run": stored_path(run_dir, out), "first": first, "last": last, "every": every,
                       "iterations": next(iter(its.values())) if same else its}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        for skill, ck in averaged.items():
            atomic_torch_save(ck, tmp / "experts" / skill / "policy.pt")
        (tmp / "config.yaml").write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return its
