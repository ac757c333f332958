"""The error types rpgkit raises for bad input. Messages name the file, the field and what was expected."""

from __future__ import annotations


class RpgkitError(Exception):
    """Base class of every error rpgkit raises on purpose."""


class MotionFormatError(RpgkitError):
    """A motion file is missing a field, has the wrong shape, NaNs or wrong units."""

    def __init__(self, path: object, field: str | None, problem: str) -> None:
        where = f"{path}" if field is None else f"{path}: field {field!r}"
        super().__init__(f"{where}: {problem}")
        self.path = path
        self.field = field


class UnknownNameError(RpgkitError, KeyError):
    """A joint, body, skill or preset name that does not exist; the message lists the valid ones."""

    def __init__(self, kind: str, name: str, valid: list[str] | tuple[str, ...]) -> None:
        super().__init__(f"unknown {kind} {name!r}; valid {kind}s: {list(valid)}")

    def __str__(self) -> str:  # KeyError would otherwise repr() the message
        return str(self.args[0])


class Interrupted(RpgkitError):
    """Ctrl-C: the work stopped cleanly (the message says what was saved); the CLI exits with 130."""

    exit_code = 130
