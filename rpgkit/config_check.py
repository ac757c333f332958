"""Check config values against their dataclass's type hints (and a small table of ranges) when read.

A YAML typo such as ``num_envs: many``, ``ppo: 5`` or ``save_interval: 0`` must fail when the config
is read, naming the file and the field, not hours later deep inside training. :func:`check_field` is
generic over type hints, so a field added to a config is checked without touching this module; ranges
are keyed by field name (the same name means the same thing in every rpgkit config).
"""

from __future__ import annotations

import math
import types
import typing

from rpgkit.errors import RpgkitError

# field name -> (low, high, low inclusive); None = unbounded. Fields not listed only get a type check.
_POSITIVE, _NON_NEGATIVE, _FRACTION = (0.0, None, False), (0.0, None, True), (0.0, 1.0, True)
RANGES: dict[str, tuple[float | None, float | None, bool]] = {
    **{k: (1, None, True) for k in ("num_envs", "save_interval", "torch_threads", "decimation", "num_threads",
                                     "physics_threads", "num_steps_per_env", "num_learning_epochs",
                                     "num_mini_batches")},
    **{k: _POSITIVE for k in ("learning_rate", "critic_learning_rate", "init_noise_std", "clip_param",
                              "max_grad_norm", "desired_kl", "sim_dt", "friction", "action_clip",
                              "curriculum_up_len", "curriculum_down_len")},
    **{k: _NON_NEGATIVE for k in ("iterations", "max_jump", "entropy_coef", "value_loss_coef", "obs_noise",
                                  "control_delay", "smooth_coef", "body_dist_min", "height_limit")},
    **{k: _FRACTION for k in ("gamma", "lam", "p_trans", "p_jump")},
}


_NAMES = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}


def _describe(hint) -> str:
    return _NAMES.get(hint) or f"a {getattr(hint, '__name__', None) or str(hint).replace('typing.', '')}"


def _range_check(where: str, name: str, value) -> None:
    lo, hi, inclusive = RANGES.get(name, (None, None, True))
    if lo is not None and (value < lo or (value == lo and not inclusive)):
        raise RpgkitError(f"{where}: field {name!r} = {value!r} must be {'>=' if inclusive else '>'} {lo:g}")
    if hi is not None and value > hi:
        raise RpgkitError(f"{where}: field {name!r} = {value!r} must be <= {hi:g}")


def _coerce(where: str, name: str, hint, value):
    """``value`` as type ``hint`` (int -> float, list -> tuple), or an error naming the field."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    bad = RpgkitError(f"{where}: field {name!r} = {value!r:.80} is not {_describe(hint)}")
    if hint is typing.Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for arg in (a for a in args if a is not type(None)):
            try:
                return _coerce(where, name, arg, value)
            except RpgkitError:
                continue
        raise bad
    if hint is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if not math.isfinite(value):
            raise RpgkitError(f"{where}: field {name!r} = {value!r} is not a finite number")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise bad
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise bad
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(where, f"{name}[{i}]", args[0], v) for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise RpgkitError(f"{where}: field {name!r} = {value!r:.80} needs {len(args)} values, got {len(value)}")
        if not args:
            return tuple(value)
        return tuple(_coerce(where, f"{name}[{i}]", args[i], v) for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise bad
        kt, vt = args if args else (typing.Any, typing.Any)
        return {_coerce(where, f"{name} key", kt, k): _coerce(where, f"{name}.{k}", vt, v) for k, v in value.items()}
    return value  # other types (enums, paths, ...) are left to the dataclass


def check_field(where: str, name: str, hint, value):
    """The checked (and coerced) value of config field ``name`` with type ``hint``."""
    value = _coerce(where, name, hint, value)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        _range_check(where, name, value)
    elif isinstance(value, tuple) and name.endswith("_dims"):
        for v in value:
            if not isinstance(v, int) or v < 1:
                raise RpgkitError(f"{where}: field {name!r} = {list(value)!r}: widths must be integers >= 1")
    return value


def check_mapping(where: str, cls, value) -> dict:
    """Refuse a non-mapping where the fields of dataclass ``cls`` are expected (``ppo: 5``)."""
    if not isinstance(value, dict):
        raise RpgkitError(f"{where}: expected a mapping of {cls.__name__} fields, got {value!r:.80}")
    return value


def read_yaml_mapping(path, what: str = "config") -> dict:
    """The mapping in YAML file ``path`` (empty file: ``{}``); one-line errors for every way it can be wrong."""
    from pathlib import Path

    import yaml

    path = Path(path)
    if not path.is_file():
        raise RpgkitError(f"{what} {path} not found" if not path.exists() else f"{path}: is a folder, not a {what}")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise RpgkitError(f"{path}: not a text file (a YAML {what} was expected)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise RpgkitError(f"{path}: not valid YAML{at} ({getattr(exc, 'problem', None) or 'syntax error'})") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise RpgkitError(f"{path}: expected a mapping of {what} fields, got {type(doc).__name__}")
    return doc


def check_fields(where: str, cls, values: dict) -> dict:
    """:func:`check_field` on each ``{name: value}`` of dataclass ``cls`` (flat configs)."""
    hints = typing.get_type_hints(cls)
    return {k: check_field(where, k, hints[k], v) if k in hints else v for k, v in values.items()}
