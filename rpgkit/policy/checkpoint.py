"""Expert checkpoints: one torch file per expert with everything a runner outside training needs.

Keys: ``actor_state_dict``, ``critic_state_dict``, ``optimizer_state_dict``, ``iteration``, ``skill``,
``obs_layout`` ({"policy": [(name, size), ...], "critic": [...]}), ``joint_names``, ``kp``, ``kd``,
``action_scale``, ``default_joint_pos``, ``robot`` (variant), ``gains``, ``config`` (resolved
``TrainConfig`` as a dict), ``git_revision``, ``actor_hidden_dims``, ``activation``,
``obs_normalizer`` ({"mean", "std"}), ``sigma`` (adaptive tracking sigma of this skill), ``clips``
(the clips it trained on as tracked: source, frames and :meth:`RobotMotion.fingerprint`; since 2026-12-22).

``policy.pt`` next to them is the same without critic and optimizer (for committing and deploying).
``load_expert(path)`` gives an :class:`ExpertPolicy`: a deterministic ``nn.Module`` mapping the actor
observation (N, 715) to actions (N, 23); PD targets are ``default_joint_pos + action_scale * action``.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from rpgkit.atomic import atomic_path
from rpgkit.errors import RpgkitError
from rpgkit.safe_load import load_checkpoint

CHECKPOINT_VERSION = 1


def git_revision(repo: Path | None = None) -> str:
    """``git describe --always --dirty`` of the rpgkit checkout, or ``unknown``."""
    repo = repo or Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(
            ["git", "-C", str(repo), "describe", "--always", "--dirty"],
            check=False,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def atomic_torch_save(obj: dict, path: Path) -> None:
    with atomic_path(path, suffix=".tmp") as tmp:
        torch.save(obj, tmp)


def build_actor(
    obs_dim: int,
    num_actions: int,
    hidden_dims,
    activation: str,
    init_std: float,
    obs_normalization: bool,
    critic_dim: int | None = None,
) -> tuple[MLPModel, MLPModel | None]:
    """rsl-rl ``MLPModel`` actor (Gaussian head) and, if ``critic_dim``, a critic with the same body."""
    obs = TensorDict({"policy": torch.zeros(1, obs_dim), "critic": torch.zeros(1, critic_dim or 1)}, batch_size=[1])
    groups = {"actor": ["policy"], "critic": ["critic"]}
    actor = MLPModel(
        obs,
        groups,
        "actor",
        num_actions,
        hidden_dims=list(hidden_dims),
        activation=activation,
        obs_normalization=obs_normalization,
        distribution_cfg={"class_name": "GaussianDistribution", "init_std": init_std},
    )
    critic = None
    if critic_dim is not None:
        critic = MLPModel(
            obs,
            groups,
            "critic",
            1,
            hidden_dims=list(hidden_dims),
            activation=activation,
            obs_normalization=obs_normalization,
        )
    return actor, critic


class ExpertPolicy(torch.nn.Module):
    """A trained expert: ``forward(obs (N, 715)) -> action (N, 23)``, deterministic (the Gaussian mean).

    Attributes: ``skill``, ``robot``, ``joint_names``, ``kp``, ``kd``, ``action_scale``,
    ``default_joint_pos`` (tensors in policy joint order), ``obs_layout``, ``config``, ``iteration``.
    """

    def __init__(self, ckpt: dict) -> None:
        super().__init__()
        layout = ckpt["obs_layout"]
        self.obs_layout = {k: [tuple(x) for x in v] for k, v in layout.items()}
        self.obs_dim = sum(s for _, s in self.obs_layout["policy"])
        self.num_actions = len(ckpt["joint_names"])
        self.actor, _ = build_actor(
            self.obs_dim, self.num_actions, ckpt["actor_hidden_dims"], ckpt["activation"], 1.0, True
        )
        self.actor.load_state_dict(ckpt["actor_state_dict"])
        self.actor.eval()
        self.skill: str = ckpt["skill"]
        self.robot: str = ckpt["robot"]
        self.joint_names: tuple[str, ...] = tuple(ckpt["joint_names"])
        self.register_buffer("kp", torch.as_tensor(ckpt["kp"], dtype=torch.float32))
        self.register_buffer("kd", torch.as_tensor(ckpt["kd"], dtype=torch.float32))
        self.register_buffer("default_joint_pos", torch.as_tensor(ckpt["default_joint_pos"], dtype=torch.float32))
        self.action_scale = float(ckpt["action_scale"])
        self.config: dict = ckpt["config"]
        self.iteration: int = int(ckpt["iteration"])
        self.git_revision: str = ckpt.get("git_revision", "unknown")

    @torch.no_grad()
    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.shape[-1] != self.obs_dim:
            raise RpgkitError(f"expert {self.skill!r} expects observations of size {self.obs_dim}, got {obs.shape[-1]}")
        td = TensorDict({"policy": obs}, batch_size=[obs.shape[0]])
        return self.actor(td)

    def joint_targets(self, action: torch.Tensor) -> torch.Tensor:
        """PD targets [rad] of an action (N, 23)."""
        return self.default_joint_pos + self.action_scale * action


def trained_clips(motions, skill: str) -> list[dict]:
    """What an expert checkpoint records of the clips of ``skill`` it tracked (:func:`check_trained_clips`)."""
    return [{"source": str(m.source), "num_frames": int(m.num_frames), "fingerprint": m.fingerprint()}
            for m in motions if m.skill == skill]


def check_trained_clips(ckpt: dict, motions, where: str, clips_from: str) -> None:
    """Refuse to pair an expert with clips of its skill other than those it trained on.

    For clips an expert's run folder names (a manifest path in ``config.yaml``): when that manifest changes
    after training, the expert would observe a clip it never saw without a word. Clips a caller passes on
    purpose are not checked; neither are checkpoints written before ``clips`` was recorded.
    """
    stored = ckpt.get("clips")
    if not stored:
        return
    now = trained_clips(motions, ckpt["skill"])
    if sorted(c["fingerprint"] for c in now) != sorted(c["fingerprint"] for c in stored):
        was = ", ".join(f"{c['source'] or '?'} ({c['num_frames']} frames, {c['fingerprint']})" for c in stored)
        got = ", ".join(f"{c['source'] or '?'} ({c['num_frames']} frames, {c['fingerprint']})" for c in now)
        raise RpgkitError(
            f"{where}: expert {ckpt['skill']!r} trained on {was or 'no clip'}, but {clips_from} now gives "
            f"{got or 'no clip of that skill'}; pass --motions with the clips it trained on"
        )


# Fields a deployed/frozen expert does not need (the slim ``policy.pt`` drops them).
TRAINING_ONLY_FIELDS = ("critic_state_dict", "optimizer_state_dict")


def write_policy_file(ckpt: dict, path: str | os.PathLike) -> Path:
    """Save ``ckpt`` without its training-only fields (about 1/6 of the size): what ``load_expert`` needs."""
    path = Path(path)
    atomic_torch_save({k: v for k, v in ckpt.items() if k not in TRAINING_ONLY_FIELDS}, path)
    return path


def folder_checkpoint(folder: str | os.PathLike) -> Path | None:
    """The checkpoint a run folder offers: ``latest.pt`` (full, local) else ``policy.pt`` (slim, committed)."""
    for name in ("latest.pt", "policy.pt"):
        if (Path(folder) / name).is_file():
            return Path(folder) / name
    return None


def load_expert_checkpoint(path: str | os.PathLike) -> dict:
    path = Path(path)
    if path.is_dir():
        path = folder_checkpoint(path) or path / "latest.pt"
    if not path.is_file():
        raise RpgkitError(f"expert checkpoint {path} not found")
    return checked_expert_checkpoint(load_checkpoint(path, "expert checkpoint"), path)


def checked_expert_checkpoint(ckpt, path: str | os.PathLike) -> dict:
    """``ckpt`` (already read from ``path``) if it has an expert checkpoint's fields, else one clear error."""
    if not isinstance(ckpt, dict):
        raise RpgkitError(f"{path}: not an rpgkit expert checkpoint (a {type(ckpt).__name__}, not a dict)")
    missing = [k for k in ("actor_state_dict", "obs_layout", "joint_names", "skill", "kp", "kd") if k not in ckpt]
    if missing:
        raise RpgkitError(f"{path}: not an rpgkit expert checkpoint, missing fields {missing}")
    return ckpt


def load_expert(path: str | os.PathLike) -> ExpertPolicy:
    """The expert saved at ``path`` (a ``model_<iter>.pt``/``latest.pt`` file or an expert folder)."""
    return ExpertPolicy(load_expert_checkpoint(path))


def load_experts(run_dir: str | os.PathLike) -> dict[str, ExpertPolicy]:
    """All experts of a run (``RUN_DIR/experts/<skill>/latest.pt``, else the slim ``policy.pt``), by skill."""
    root = Path(run_dir) / "experts"
    if not root.is_dir():
        raise RpgkitError(f"{run_dir}: no experts/ folder (is this an rpgkit train run?)")
    out = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        if (f := folder_checkpoint(d)) is not None:
            e = load_expert(f)
            out[e.skill] = e
    if not out:
        raise RpgkitError(f"{root}: no expert checkpoints (latest.pt or policy.pt) found")
    return out
