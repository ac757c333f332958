"""ONNX export of rpgkit policies with the metadata a runner needs, and reading it back.

An exported file is self-describing: besides the network it carries the robot variant, the joint
order, PD gains, default pose, action scale, control period and the ordered observation layout
(term names and sizes), so a sim2sim runner or the robot bridge needs nothing else. The metadata lives
in ONNX ``metadata_props``: one ``rpgkit`` key holding the whole record as JSON (the source of truth)
plus flat comma-separated keys (``joint_names``, ``joint_stiffness``, ...) in the style mjlab uses, so
other tools can read them without rpgkit.

The action convention is ASAP/PBHC's: ``q_target = default_joint_pos + action_scale * action``.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from rpgkit.atomic import atomic_path
from rpgkit.errors import RpgkitError

METADATA_VERSION = 1
POLICY_KINDS = ("expert", "gated", "locomotion")


class PolicyFileError(RpgkitError):
    """An exported policy file is missing, unreadable, or its metadata is incomplete."""

    def __init__(self, path: object, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path


@dataclass(frozen=True)
class PolicyMetadata:
    """What a runner needs to drive a policy. Per-joint arrays follow ``joint_names``.

    Attributes:
        kind: ``expert`` (one tracking skill), ``gated`` (gate + experts) or ``locomotion``.
        robot: robot variant the policy was trained on (``g1_23dof`` | ``g1_29dof``).
        joint_names: action / observation joint order.
        kp, kd: PD gains [N m/rad], [N m s/rad] per joint.
        default_joint_pos: target when the action is 0 [rad].
        action_scale: [rad per unit action].
        control_dt: policy period [s] (0.02 = 50 Hz).
        obs_terms: ordered ``(name, size)`` of the flat observation vector.
        action_joint_names: joints the action drives, if fewer than ``joint_names`` (e.g. legs only).
        skills: the skill names (expert order) for gated policies; the task one-hot follows this order.
        effort_limit: per-joint torque limit [N m] (optional; empty = unknown).
        extra: free-form JSON-serialisable details (training run, git revision, ...).
    """

    kind: str
    robot: str
    joint_names: tuple[str, ...]
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    default_joint_pos: tuple[float, ...]
    action_scale: float
    obs_terms: tuple[tuple[str, int], ...]
    control_dt: float = 0.02
    action_joint_names: tuple[str, ...] = ()
    skills: tuple[str, ...] = ()
    effort_limit: tuple[float, ...] = ()
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in POLICY_KINDS:
            raise RpgkitError(f"unknown policy kind {self.kind!r}; valid kinds: {list(POLICY_KINDS)}")
        n = len(self.joint_names)
        for name in ("kp", "kd", "default_joint_pos"):
            if len(getattr(self, name)) != n:
                raise RpgkitError(
                    f"policy metadata: {name} has {len(getattr(self, name))} values, "
                    f"expected one per joint ({n})"
                )
        if self.effort_limit and len(self.effort_limit) != n:
            raise RpgkitError(
                f"policy metadata: effort_limit has {len(self.effort_limit)} values, expected {n}"
            )
        unknown = [j for j in self.action_joint_names if j not in self.joint_names]
        if unknown:
            raise RpgkitError(f"policy metadata: action joints {unknown} are not in joint_names")

    @property
    def obs_dim(self) -> int:
        return int(sum(size for _, size in self.obs_terms))

    @property
    def action_dim(self) -> int:
        return len(self.action_joint_names or self.joint_names)

    @classmethod
    def for_robot(
        cls, robot, *, kind: str, obs_terms, skills=(), extra=None, control_dt: float = 0.02
    ) -> PolicyMetadata:
        """Metadata from an :class:`rpgkit.robot.Robot` (its joint order, gains, default pose, scale)."""
        return cls(
            kind=kind,
            robot=robot.variant,
            joint_names=tuple(robot.joint_names),
            kp=_floats(robot.kp),
            kd=_floats(robot.kd),
            default_joint_pos=_floats(robot.default_joint_pos),
            action_scale=float(robot.action_scale),
            obs_terms=tuple((str(n), int(s)) for n, s in obs_terms),
            control_dt=control_dt,
            skills=tuple(skills),
            effort_limit=_floats(robot.effort_limit),
            extra=dict(extra or {}),
        )

    def to_json(self) -> str:
        d = asdict(self)
        d["metadata_version"] = METADATA_VERSION
        return json.dumps(d)

    @classmethod
    def from_json(cls, text: str, path: object = "<metadata>") -> PolicyMetadata:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise PolicyFileError(path, f"metadata 'rpgkit' is not valid JSON ({exc})") from None
        version = d.pop("metadata_version", None)
        if version != METADATA_VERSION:
            raise PolicyFileError(
                path, f"metadata_version {version!r} is not supported (expected {METADATA_VERSION})"
            )
        required = [
            f
            for f in (
                "kind",
                "robot",
                "joint_names",
                "kp",
                "kd",
                "default_joint_pos",
                "action_scale",
                "obs_terms",
            )
            if f not in d
        ]
        if required:
            raise PolicyFileError(path, f"metadata lacks fields {required}")
        for key in (
            "joint_names",
            "kp",
            "kd",
            "default_joint_pos",
            "action_joint_names",
            "skills",
            "effort_limit",
        ):
            if key in d:
                d[key] = tuple(d[key])
        d["obs_terms"] = tuple((str(n), int(s)) for n, s in d["obs_terms"])
        try:
            return cls(**d)
        except (TypeError, RpgkitError) as exc:
            raise PolicyFileError(path, f"invalid metadata: {exc}") from None

    def to_onnx_props(self) -> dict[str, str]:
        """``metadata_props`` entries: the JSON record plus mjlab-style flat keys."""
        csv = lambda xs: ",".join(str(x) for x in xs)  # noqa: E731
        return {
            "rpgkit": self.to_json(),
            "robot": self.robot,
            "policy_kind": self.kind,
            "joint_names": csv(self.joint_names),
            "joint_stiffness": csv(self.kp),
            "joint_damping": csv(self.kd),
            "default_joint_pos": csv(self.default_joint_pos),
            "action_scale": str(self.action_scale),
            "control_dt": str(self.control_dt),
            "observation_names": csv(n for n, _ in self.obs_terms),
            "observation_sizes": csv(s for _, s in self.obs_terms),
            "skills": csv(self.skills),
        }


def _floats(a) -> tuple[float, ...]:
    return tuple(float(x) for x in np.asarray(a, dtype=np.float64).reshape(-1))


def export_onnx(
    module,
    metadata: PolicyMetadata,
    path: str | os.PathLike,
    *,
    input_name: str = "obs",
    output_names: tuple[str, ...] = ("actions",),
    opset: int = 17,
) -> Path:
    """Trace ``module`` (obs ``(B, obs_dim)`` -> actions ``(B, action_dim)`` [, more outputs]) to ONNX.

    The batch axis stays dynamic. The file is written atomically (temp file + rename) and carries
    ``metadata`` in ``metadata_props``. Returns the path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    was_training = module.training
    module.eval()
    dummy = torch.zeros(1, metadata.obs_dim, dtype=torch.float32)
    with torch.no_grad():
        out = module(dummy)
    outs = out if isinstance(out, tuple) else (out,)
    if len(outs) != len(output_names):
        raise RpgkitError(
            f"export_onnx: module returns {len(outs)} outputs, names given: {list(output_names)}"
        )
    if outs[0].shape[-1] != metadata.action_dim:
        raise RpgkitError(
            f"export_onnx: module outputs {outs[0].shape[-1]} actions, metadata expects "
            f"{metadata.action_dim} ({len(metadata.action_joint_names or metadata.joint_names)} joints)"
        )
    try:
        with atomic_path(path) as tmp, warnings.catch_warnings():
            # The TorchScript exporter is exact and fast for plain MLPs; silence its deprecation notice.
            warnings.simplefilter("ignore")
            torch.onnx.export(
                module,
                (dummy,),
                str(tmp),
                input_names=[input_name],
                output_names=list(output_names),
                dynamic_axes={input_name: {0: "batch"}, **{n: {0: "batch"} for n in output_names}},
                opset_version=opset,
                dynamo=False,
            )
            import onnx  # here, not at module level: importing onnx costs seconds in every eval worker

            model = onnx.load(tmp)
            del model.metadata_props[:]
            for k, v in metadata.to_onnx_props().items():
                entry = model.metadata_props.add()
                entry.key, entry.value = k, v
            onnx.checker.check_model(model)
            onnx.save(model, tmp)
    finally:
        module.train(was_training)
    return path


def read_onnx_props(path: str | os.PathLike) -> dict[str, str]:
    """The ``metadata_props`` of an ONNX file (any exporter's), without loading external weights."""
    path = Path(path)
    if not path.is_file():
        raise PolicyFileError(path, "file not found")
    try:
        import onnx

        model = onnx.load(str(path), load_external_data=False)
    except Exception as exc:  # onnx raises DecodeError and friends
        raise PolicyFileError(path, f"not an ONNX model ({exc.__class__.__name__}: {exc})") from None
    return {p.key: p.value for p in model.metadata_props}


def read_onnx_metadata(path: str | os.PathLike) -> PolicyMetadata:
    """The :class:`PolicyMetadata` stored in an rpgkit-exported ONNX file."""
    path = Path(path)
    props = read_onnx_props(path)
    if "rpgkit" not in props:
        raise PolicyFileError(
            path,
            f"has no rpgkit metadata (exported by another tool?); metadata keys present: {sorted(props)}",
        )
    return PolicyMetadata.from_json(props["rpgkit"], path)


class OnnxPolicy:
    """An exported policy run with onnxruntime: ``__call__(obs (B, obs_dim)) -> actions (B, A)``."""

    def __init__(self, path: str | os.PathLike, metadata: PolicyMetadata | None = None) -> None:
        import onnxruntime as ort

        self.path = Path(path)
        self.metadata = metadata if metadata is not None else read_onnx_metadata(self.path)
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1  # a 50 Hz MLP gains nothing from threads and must not steal cores
        self.session = ort.InferenceSession(
            str(self.path), sess_options=opts, providers=["CPUExecutionProvider"]
        )
        self.input_name = self.session.get_inputs()[0].name
        self.output_names = [o.name for o in self.session.get_outputs()]
        width = self.session.get_inputs()[0].shape[-1]
        if isinstance(width, int) and width != self.metadata.obs_dim:
            raise PolicyFileError(
                self.path,
                f"network input has {width} values but the metadata's observation "
                f"layout sums to {self.metadata.obs_dim}",
            )

    def run(self, obs: np.ndarray) -> list[np.ndarray]:
        """All outputs for ``obs`` (B, obs_dim) or (obs_dim,)."""
        x = np.asarray(obs, dtype=np.float32)
        x = x[None] if x.ndim == 1 else x
        return self.session.run(self.output_names, {self.input_name: x})

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.run(obs)[0]


def onnx_parity(module, path: str | os.PathLike, obs) -> float:
    """Largest absolute difference between ``module(obs)`` (torch) and the exported file's output."""
    x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
    module.eval()
    with torch.no_grad():
        ref = module(x)
    ref = ref if isinstance(ref, tuple) else (ref,)
    got = OnnxPolicy(path).run(x.numpy())
    return float(max(np.abs(r.numpy() - g).max() for r, g in zip(ref, got, strict=True)))
