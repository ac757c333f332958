"""The RPG gating policy: a softmax gate over 2N weights that blends N frozen experts per body half.

Paper, "Gating Policy Training": the gate sees the experts' observation ``S_t`` (715) plus the one-hot
task vector ``c_t`` (N) and outputs ``w_t = [w^{u,1..N}, w^{l,1..N}]`` through a softmax; the action is

    a^g_t = sum_{p in {u, l}} sum_m w_t^{p,m} pi^m_p(S_t)

where ``pi^m_u`` are expert m's 8 arm joints (upper body) and ``pi^m_l`` its 15 leg and waist joints
(lower body). Each half's N weights are one softmax, so they sum to 1.

Objects here:

- :class:`GatingNetwork` — the gate MLP (ELU) ending in the per-half softmax, ``(B, 715+N) -> (B, 2, N)``;
- :func:`mix_expert_actions` — the blend above, a pure function;
- :class:`GatedPolicy` — gate + frozen experts as one ``nn.Module``: ``forward(obs (B, 715+N)) ->
  (action (B, 23), weights (B, 2N))``; expert parameters never require gradients;
- :func:`check_experts_compatible` — experts must share robot variant, joint order, observation
  layout, action scale, default pose and PD gains (else a clear error naming expert and field);
- :func:`save_gated_bundle` / :func:`load_gated_bundle` — one file holding gate, experts and the
  skills' reference motions, loadable as a single policy.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from torch import nn

from rpgkit.errors import RpgkitError
from rpgkit.motionlib import RobotMotion
from rpgkit.policy.checkpoint import ExpertPolicy, atomic_torch_save, folder_checkpoint, git_revision
from rpgkit.robot import load_robot
from rpgkit.safe_load import load_checkpoint

BUNDLE_KIND = "rpgkit_gated_policy"
BUNDLE_VERSION = 1


class GatingNetwork(nn.Module):
    """``(B, obs_dim + N) -> (B, 2, N)`` weights: row 0 upper body, row 1 lower body; rows sum to 1.

    Args:
        in_dim: gate input size (expert observation + task one-hot).
        num_experts: N.
        hidden_dims: MLP widths (a light gate: the experts do the heavy lifting).
    """

    def __init__(self, in_dim: int, num_experts: int, hidden_dims=(256, 128)) -> None:
        super().__init__()
        self.in_dim, self.num_experts = int(in_dim), int(num_experts)
        self.hidden_dims = tuple(int(h) for h in hidden_dims)
        layers: list[nn.Module] = []
        last = self.in_dim
        for h in self.hidden_dims:
            layers += [nn.Linear(last, h), nn.ELU()]
            last = h
        layers.append(nn.Linear(last, 2 * self.num_experts))
        self.mlp = nn.Sequential(*layers)
        # Input normalization (running statistics kept by the gating runner; identity until then).
        self.register_buffer("in_mean", torch.zeros(self.in_dim))
        self.register_buffer("in_std", torch.ones(self.in_dim))
        # Start uniform: the last layer at zero gives equal weights, so no expert is favoured a priori.
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp((x - self.in_mean) / self.in_std).view(-1, 2, self.num_experts)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.softmax(self.logits(x), dim=-1)


def mix_expert_actions(
    expert_actions: torch.Tensor, weights: torch.Tensor, upper_ids: torch.Tensor, lower_ids: torch.Tensor
) -> torch.Tensor:
    """Blend expert actions per body half.

    Args:
        expert_actions: (B, N, J) every expert's action.
        weights: (B, 2, N) gate weights, row 0 upper, row 1 lower.
        upper_ids, lower_ids: joint indices of each half (together a partition of J).

    Returns:
        (B, J) the gated action.
    """
    out = torch.empty(
        expert_actions.shape[0], expert_actions.shape[2], dtype=expert_actions.dtype, device=expert_actions.device
    )
    out[:, upper_ids] = torch.einsum("bn,bnj->bj", weights[:, 0], expert_actions[:, :, upper_ids])
    out[:, lower_ids] = torch.einsum("bn,bnj->bj", weights[:, 1], expert_actions[:, :, lower_ids])
    return out


_MATCH_FIELDS = ("robot", "joint_names", "obs_layout", "action_scale", "default_joint_pos", "kp", "kd")


def _field(expert, name: str):
    v = getattr(expert, name)
    if name == "obs_layout":
        return [tuple(x) for x in v["policy"]]
    if isinstance(v, torch.Tensor):
        return v.detach().cpu().numpy().round(6).tolist()
    return v


def check_experts_compatible(experts: list, where: str = "experts") -> None:
    """Raise if the experts disagree on robot variant, joint order, observation layout, action scale,
    default pose or PD gains (their actions could not be blended)."""
    if not experts:
        raise RpgkitError(f"{where}: no experts given")
    ref = experts[0]
    for e in experts[1:]:
        for f in _MATCH_FIELDS:
            a, b = _field(ref, f), _field(e, f)
            if a != b:
                detail = ""
                if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and len(a) == len(b):
                    i = next(i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y)
                    detail = f" (first difference at index {i}: {a[i]!r} vs {b[i]!r})"
                elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
                    detail = f" ({len(a)} vs {len(b)} entries)"
                else:
                    detail = f" ({a!r} vs {b!r})"
                raise RpgkitError(
                    f"{where}: expert {e.skill!r} does not match expert {ref.skill!r} in {f}{detail}; "
                    "all experts of a gate must be trained for the same robot, joint order and observation layout"
                )


class GatedPolicy(nn.Module):
    """Gate + frozen experts: ``forward(obs (B, obs_dim + N)) -> (action (B, J), weights (B, 2N))``.

    ``obs`` is the experts' observation followed by the task one-hot ``c_t`` (expert order =
    ``skills``). ``weights`` is laid out as the paper's ``[w^{u,1..N}, w^{l,1..N}]``.
    """

    def __init__(self, experts: list, gate: GatingNetwork | None = None, gate_hidden_dims=(256, 128)) -> None:
        super().__init__()
        check_experts_compatible(experts)
        e0 = experts[0]
        self.skills: tuple[str, ...] = tuple(e.skill for e in experts)
        if len(set(self.skills)) != len(self.skills):
            raise RpgkitError(f"experts: each skill needs exactly one expert, got {list(self.skills)}")
        self.experts = nn.ModuleList(experts)
        for p in self.experts.parameters():
            p.requires_grad_(False)
        self.experts.eval()
        self.obs_dim = int(e0.obs_dim)
        self.num_experts = len(experts)
        self.joint_names: tuple[str, ...] = tuple(e0.joint_names)
        self.robot: str = e0.robot
        self.obs_layout = e0.obs_layout
        self.action_scale = float(e0.action_scale)
        r = load_robot(self.robot)
        if tuple(r.joint_names) != self.joint_names:
            raise RpgkitError(f"experts' joint order differs from rpgkit's {self.robot} order")
        self.register_buffer("upper_ids", torch.as_tensor(r.upper_body_joint_ids, dtype=torch.long))
        self.register_buffer("lower_ids", torch.as_tensor(r.lower_body_joint_ids, dtype=torch.long))
        self.gate = (
            gate
            if gate is not None
            else GatingNetwork(self.obs_dim + self.num_experts, self.num_experts, gate_hidden_dims)
        )
        if self.gate.in_dim != self.obs_dim + self.num_experts or self.gate.num_experts != self.num_experts:
            raise RpgkitError(
                f"gate takes {self.gate.in_dim} inputs for {self.gate.num_experts} experts; expected "
                f"{self.obs_dim + self.num_experts} for {self.num_experts}"
            )

    def train(self, mode: bool = True) -> GatedPolicy:
        super().train(mode)
        self.experts.eval()  # experts stay in inference mode (their normalizers must not update)
        return self

    def expert_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, N, J) every expert's deterministic action for the expert part of ``obs``."""
        s = obs[:, : self.obs_dim]
        with torch.no_grad():
            return torch.stack([e(s) for e in self.experts], dim=1)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        w = self.gate(obs)
        a = mix_expert_actions(self.expert_actions(obs), w, self.upper_ids, self.lower_ids)
        return a, w.reshape(-1, 2 * self.num_experts)

    def task_onehot(self, skill: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.one_hot(skill.long(), self.num_experts).float()


# ------------------------------------------------------------------------------------------------
# Bundle: gate + experts (+ reference motions) in one file
# ------------------------------------------------------------------------------------------------


def motion_record(m) -> dict:
    """A compact record of a RobotMotion, tensors only (bodies are recomputed on load; older bundles hold numpy)."""
    return {
        "fps": float(m.fps),
        "robot": m.robot,
        "joint_names": list(m.joint_names),
        "joint_pos": torch.as_tensor(np.asarray(m.joint_pos, dtype=np.float32)),
        "root_pos": torch.as_tensor(np.asarray(m.root_pos, np.float32)),
        "root_quat": torch.as_tensor(np.asarray(m.root_quat, np.float32)),
        "skill": m.skill,
        "source": m.source,
    }


def motion_from_record(rec: dict):
    return RobotMotion(
        fps=rec["fps"],
        robot=rec["robot"],
        joint_names=tuple(rec["joint_names"]),
        joint_pos=np.asarray(rec["joint_pos"], np.float64),
        root_pos=np.asarray(rec["root_pos"], np.float64),
        root_quat=np.asarray(rec["root_quat"], np.float64),
        skill=rec["skill"],
        source=rec["source"],
    )


def save_gated_bundle(
    path: str | os.PathLike,
    policy: GatedPolicy,
    expert_checkpoints: list[dict],
    motions: list | None = None,
    extra: dict | None = None,
) -> Path:
    """Write gate + experts (their full checkpoints) + the skills' motions to ``path`` atomically."""
    path = Path(path)
    first = expert_checkpoints[0]
    bundle = {
        "kind": BUNDLE_KIND,
        "version": BUNDLE_VERSION,
        "skills": list(policy.skills),
        "gate_state_dict": policy.gate.state_dict(),
        "gate_in_dim": policy.gate.in_dim,
        "gate_hidden_dims": list(policy.gate.hidden_dims),
        "experts": expert_checkpoints,
        "motions": [motion_record(m) for m in (motions or [])],
        "robot": policy.robot,
        "joint_names": list(policy.joint_names),
        "obs_layout": policy.obs_layout,
        "kp": list(first["kp"]),
        "kd": list(first["kd"]),
        "default_joint_pos": list(first["default_joint_pos"]),
        "action_scale": policy.action_scale,
        "git_revision": git_revision(),
        **(extra or {}),
    }
    atomic_torch_save(bundle, path)
    return path


def read_bundle(path: str | os.PathLike) -> dict:
    path = Path(path)
    if path.is_dir():
        path = folder_checkpoint(path / "gating") or folder_checkpoint(path) or path / "gating" / "latest.pt"
    if not path.is_file():
        raise RpgkitError(f"gated policy bundle {path} not found")
    return checked_bundle(load_checkpoint(path, "gated policy bundle"), path)


def checked_bundle(d, path: str | os.PathLike) -> dict:
    """``d`` (already read from ``path``) if it is a bundle of this version, else one clear error."""
    if not isinstance(d, dict) or d.get("kind") != BUNDLE_KIND:
        raise RpgkitError(
            f"{path}: not an rpgkit gated-policy bundle (kind {d.get('kind') if isinstance(d, dict) else None!r})"
        )
    if d.get("version") != BUNDLE_VERSION:
        raise RpgkitError(f"{path}: bundle version {d.get('version')!r} is not supported (expected {BUNDLE_VERSION})")
    d["_path"] = str(path)
    return d


def load_gated_bundle(path: str | os.PathLike) -> tuple[GatedPolicy, dict]:
    """``(GatedPolicy, bundle dict)`` from a bundle file (or a gating run folder)."""
    return gated_policy(read_bundle(path))


def gated_policy(d: dict) -> tuple[GatedPolicy, dict]:
    """``(GatedPolicy, d)`` from a bundle dict that :func:`checked_bundle` passed."""
    experts = [ExpertPolicy(ck) for ck in d["experts"]]
    gate = GatingNetwork(d["gate_in_dim"], len(experts), d["gate_hidden_dims"])
    gate.load_state_dict(d["gate_state_dict"])
    policy = GatedPolicy(experts, gate)
    policy.eval()
    return policy, d
