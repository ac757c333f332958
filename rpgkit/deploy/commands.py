"""Command sources for the control pipeline: scripted timeline (YAML), terminal keyboard, Linux gamepad.

Every source answers ``poll(t) -> ControlCommand``: which skill button is held (``None`` = none, so
the robot walks), the velocity command for locomotion, and the e-stop / quit flags. The pipeline
polls once per control step (50 Hz). Sources are split into a pure *mapper* (events in, command out;
unit-tested) and a thin *reader* of the real device (terminal / ``/dev/input/js*``).

Button arbitration is the same everywhere: the most recently pressed skill button that is still held
wins, so pressing another button switches at once and releasing it falls back to the one still held.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import yaml

from rpgkit.errors import RpgkitError, UnknownNameError


class CommandFileError(RpgkitError):
    """A timeline YAML file is malformed; names the file, the entry and what was expected."""

    def __init__(self, path: object, where: str, problem: str) -> None:
        super().__init__(f"{path}: {where}: {problem}")


@dataclass(frozen=True)
class ControlCommand:
    """What the operator asks for at one instant.

    Attributes:
        skill: name of the held skill button, ``None`` when no skill is requested (locomotion).
        lin_vel: locomotion velocity command (forward, left) in the heading frame [m/s].
        yaw_rate: locomotion turn rate [rad/s], positive = counter-clockwise seen from above.
        estop: emergency stop: the pipeline and the robot bridge go to damping mode and stay there.
        quit: stop the session (end of script, Ctrl-C).
    """

    skill: str | None = None
    lin_vel: tuple[float, float] = (0.0, 0.0)
    yaw_rate: float = 0.0
    estop: bool = False
    quit: bool = False


class CommandSource(Protocol):
    def poll(self, t: float) -> ControlCommand:
        """The command at session time ``t`` [s]."""
        ...

    def close(self) -> None: ...


class HeldButtons:
    """Skill buttons currently held, in press order; the last pressed one is active."""

    def __init__(self) -> None:
        self._held: list[str] = []

    def press(self, skill: str) -> None:
        if skill in self._held:
            self._held.remove(skill)
        self._held.append(skill)

    def release(self, skill: str) -> None:
        if skill in self._held:
            self._held.remove(skill)

    def clear(self) -> None:
        self._held.clear()

    @property
    def active(self) -> str | None:
        return self._held[-1] if self._held else None


# ----------------------------------------------------------------------------------------------------
# Scripted timeline
# ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TimelineEntry:
    """From ``at`` [s] until the next entry, this command holds."""

    at: float
    command: ControlCommand


@dataclass(frozen=True)
class ScriptedTimeline:
    """A time -> command script (YAML) for tests and demos.

    File format::

        duration: 16.0          # s; the session quits here (default: last entry + 2 s)
        events:
          - {at: 0.0, stand: true}            # locomotion, zero velocity
          - {at: 1.0, hold: jump}             # jump button held from 1.0 s ...
          - {at: 3.0, hold: punch}            # ... switch to punch (jump released)
          - {at: 9.0, release: true}          # no button: back to locomotion
          - {at: 10.0, walk: [0.4, 0.0, 0.0]} # walk: forward [m/s], left [m/s], yaw rate [rad/s]
          - {at: 12.0, estop: true}

    Each entry needs ``at`` and exactly one of ``hold``, ``release``, ``stand``, ``walk``, ``estop``.
    Entries must be in increasing time.
    """

    entries: tuple[TimelineEntry, ...]
    duration: float
    source: str = "<timeline>"

    ACTIONS = ("hold", "release", "stand", "walk", "estop")

    @classmethod
    def load(cls, path: str | os.PathLike) -> ScriptedTimeline:
        path = Path(path)
        if not path.is_file():
            raise CommandFileError(path, "file", "not found")
        try:
            doc = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise CommandFileError(path, "file", f"not valid YAML ({exc})") from None
        return cls.from_dict(doc, source=str(path))

    @classmethod
    def from_dict(cls, doc, source: str = "<timeline>") -> ScriptedTimeline:
        if not isinstance(doc, dict) or not isinstance(doc.get("events"), list) or not doc["events"]:
            raise CommandFileError(
                source, "field 'events'", "expected a non-empty list of {at: s, <action>: ...}"
            )
        entries: list[TimelineEntry] = []
        for i, ev in enumerate(doc["events"]):
            where = f"events[{i}]"
            if not isinstance(ev, dict) or "at" not in ev:
                raise CommandFileError(source, where, "expected a mapping with a time 'at' [s]")
            try:
                at = float(ev["at"])
            except (TypeError, ValueError):
                raise CommandFileError(
                    source, where, f"'at' must be a number of seconds, got {ev['at']!r}"
                ) from None
            if entries and at <= entries[-1].at:
                raise CommandFileError(
                    source, where, f"'at' {at} is not after the previous entry ({entries[-1].at})"
                )
            actions = [k for k in ev if k != "at"]
            if len(actions) != 1 or actions[0] not in cls.ACTIONS:
                raise CommandFileError(
                    source, where, f"expected exactly one action of {list(cls.ACTIONS)}, got {actions}"
                )
            entries.append(TimelineEntry(at, _entry_command(source, where, actions[0], ev[actions[0]])))
        duration = float(doc.get("duration", entries[-1].at + 2.0))
        if duration <= entries[-1].at:
            raise CommandFileError(source, "field 'duration'", f"{duration} s ends before the last event")
        return cls(tuple(entries), duration, source)

    @property
    def skills(self) -> tuple[str, ...]:
        """Skill names the script uses, in order of first use."""
        seen: list[str] = []
        for e in self.entries:
            if e.command.skill and e.command.skill not in seen:
                seen.append(e.command.skill)
        return tuple(seen)

    def check_skills(self, valid: tuple[str, ...] | list[str]) -> None:
        """Raise :class:`UnknownNameError` if the script holds a skill the policy does not have."""
        for s in self.skills:
            if s not in valid:
                raise UnknownNameError(f"skill (in {self.source})", s, list(valid))

    def command_at(self, t: float) -> ControlCommand:
        if t >= self.duration:
            return ControlCommand(quit=True)
        current = ControlCommand()
        for e in self.entries:
            if e.at > t:
                break
            current = e.command
        return current

    # CommandSource
    def poll(self, t: float) -> ControlCommand:
        return self.command_at(t)

    def close(self) -> None:
        pass


def _entry_command(source: str, where: str, action: str, value) -> ControlCommand:
    if action == "hold":
        if not isinstance(value, str) or not value:
            raise CommandFileError(source, where, f"'hold' needs a skill name, got {value!r}")
        return ControlCommand(skill=value)
    if action == "walk":
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise CommandFileError(
                source, where, f"'walk' needs [forward m/s, left m/s, yaw rad/s], got {value!r}"
            )
        try:
            vx, vy, wz = (float(v) for v in value)
        except (TypeError, ValueError):
            raise CommandFileError(source, where, f"'walk' values must be numbers, got {value!r}") from None
        return ControlCommand(lin_vel=(vx, vy), yaw_rate=wz)
    if action == "estop":
        return ControlCommand(estop=bool(value))
    return ControlCommand()  # release / stand


# ----------------------------------------------------------------------------------------------------
# Keyboard (terminal)
# ----------------------------------------------------------------------------------------------------


@dataclass
class KeyboardMapper:
    """Keys -> commands. A terminal sends no key-release events, so a skill counts as *held* while the
    key's auto-repeat keeps arriving (within ``hold_timeout`` s of the last one; the first repeat comes
    after the OS delay, typically 0.25-0.6 s). ``toggle=True`` instead latches a skill until its key, or
    space, is pressed again.

    Default keys: ``1``..``9`` = skills in order; ``w``/``s`` forward/back, ``a``/``d`` left/right,
    ``q``/``e`` turn (steps of ``vel_step`` m/s and ``yaw_step`` rad/s); space = release and stop;
    ``x`` = e-stop (latched); ``Ctrl-C``/``Esc`` = quit.
    """

    skills: tuple[str, ...]
    hold_timeout: float = 0.6
    toggle: bool = False
    vel_step: float = 0.1
    yaw_step: float = 0.2
    max_vel: float = 1.0
    max_yaw: float = 1.0
    _last_seen: dict = field(default_factory=dict)
    _latched: HeldButtons = field(default_factory=HeldButtons)
    _vel: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    _estop: bool = False
    _quit: bool = False

    def key(self, t: float, ch: str) -> None:
        """Feed one key press (or auto-repeat) at time ``t``."""
        if ch in ("\x03", "\x1b"):
            self._quit = True
        elif ch == "x":
            self._estop = True
        elif ch == " ":
            self._latched.clear()
            self._last_seen.clear()
            self._vel = [0.0, 0.0, 0.0]
        elif ch.isdigit() and 1 <= int(ch) <= len(self.skills):
            skill = self.skills[int(ch) - 1]
            if self.toggle:
                if self._latched.active == skill:
                    self._latched.release(skill)
                else:
                    self._latched.press(skill)
            else:
                if skill not in self._last_seen:
                    self._latched.press(skill)  # records press order
                self._last_seen[skill] = t
        elif ch in "wsadqe" and ch:
            axis, sign = {"w": (0, 1), "s": (0, -1), "a": (1, 1), "d": (1, -1), "q": (2, 1), "e": (2, -1)}[ch]
            step = self.yaw_step if axis == 2 else self.vel_step
            lim = self.max_yaw if axis == 2 else self.max_vel
            self._vel[axis] = max(-lim, min(lim, round(self._vel[axis] + sign * step, 6)))

    def command(self, t: float) -> ControlCommand:
        if not self.toggle:
            for skill, seen in list(self._last_seen.items()):
                if t - seen > self.hold_timeout:
                    del self._last_seen[skill]
                    self._latched.release(skill)
        return ControlCommand(
            skill=None if self._estop else self._latched.active,
            lin_vel=(self._vel[0], self._vel[1]),
            yaw_rate=self._vel[2],
            estop=self._estop,
            quit=self._quit,
        )


class TerminalKeyboard:
    """Reads keys from a terminal (raw, non-blocking) into a :class:`KeyboardMapper`. POSIX only."""

    def __init__(self, mapper: KeyboardMapper, fd: int | None = None) -> None:
        import sys
        import termios
        import tty

        self.mapper = mapper
        self.fd = sys.stdin.fileno() if fd is None else fd
        if not os.isatty(self.fd):
            raise RpgkitError(
                "keyboard control needs an interactive terminal (stdin is not a TTY); "
                "use --script FILE or --gamepad instead"
            )
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)  # keys arrive one by one, no echo; Ctrl-C still raises SIGINT

    def poll(self, t: float) -> ControlCommand:
        import select

        while select.select([self.fd], [], [], 0)[0]:
            data = os.read(self.fd, 64)
            if not data:
                break
            for ch in data.decode(errors="ignore"):
                self.mapper.key(t, ch)
        return self.mapper.command(t)

    def close(self) -> None:
        import termios

        termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)


# ----------------------------------------------------------------------------------------------------
# Gamepad (Linux joystick API, /dev/input/js*)
# ----------------------------------------------------------------------------------------------------

JS_EVENT = struct.Struct("<IhBB")  # time [ms] u32, value s16, type u8, number u8 (linux/joystick.h)
JS_EVENT_BUTTON, JS_EVENT_AXIS, JS_EVENT_INIT = 0x01, 0x02, 0x80
AXIS_MAX = 32767.0


@dataclass
class GamepadMapper:
    """Joystick events -> commands. Buttons report real press/release, so a skill runs exactly while
    its button is held. Defaults follow the Linux ``xpad`` layout of an Xbox-style pad: A, B, X, Y =
    buttons 0-3 map to the first four skills; Back (6) = e-stop (latched); Start (7) = quit; left
    stick (axes 0, 1) = walk left/forward; right stick x (axis 3) = turn. Stick values inside
    ``deadzone`` (fraction of full scale) read as zero.
    """

    skills: tuple[str, ...]
    skill_buttons: tuple[int, ...] = (0, 1, 2, 3)
    estop_button: int = 6
    quit_button: int = 7
    axis_forward: int = 1  # stick up is negative on Linux
    axis_left: int = 0  # stick right is positive
    axis_yaw: int = 3
    deadzone: float = 0.1
    max_vel: tuple[float, float] = (0.8, 0.5)
    max_yaw: float = 1.0
    _held: HeldButtons = field(default_factory=HeldButtons)
    _axes: dict = field(default_factory=dict)
    _estop: bool = False
    _quit: bool = False

    def event(self, value: int, kind: int, number: int) -> None:
        kind &= ~JS_EVENT_INIT  # initial-state events carry the same meaning
        if kind == JS_EVENT_BUTTON:
            if number == self.estop_button and value:
                self._estop = True
            elif number == self.quit_button and value:
                self._quit = True
            elif number in self.skill_buttons:
                i = self.skill_buttons.index(number)
                if i < len(self.skills):
                    (self._held.press if value else self._held.release)(self.skills[i])
        elif kind == JS_EVENT_AXIS:
            self._axes[number] = value / AXIS_MAX

    def _axis(self, n: int) -> float:
        v = self._axes.get(n, 0.0)
        if abs(v) < self.deadzone:
            return 0.0
        return math.copysign((abs(v) - self.deadzone) / (1.0 - self.deadzone), v)

    def command(self) -> ControlCommand:
        vx = -self._axis(self.axis_forward) * self.max_vel[0]
        vy = -self._axis(self.axis_left) * self.max_vel[1]
        wz = -self._axis(self.axis_yaw) * self.max_yaw
        return ControlCommand(
            skill=None if self._estop else self._held.active,
            lin_vel=(vx, vy),
            yaw_rate=wz,
            estop=self._estop,
            quit=self._quit,
        )


def find_joysticks() -> list[Path]:
    return sorted(Path("/dev/input").glob("js*"))


class LinuxJoystick:
    """Reads ``js_event`` records from ``/dev/input/jsN`` (or any file descriptor) without blocking.

    A read error or a vanished device latches an e-stop: a pad that disconnects must not leave a skill
    running.
    """

    def __init__(self, mapper: GamepadMapper, device: str | os.PathLike | None = None, fd: int | None = None):
        self.mapper = mapper
        self._own_fd = fd is None
        if fd is None:
            if device is None:
                found = find_joysticks()
                if not found:
                    raise RpgkitError(
                        "no gamepad found (/dev/input/js* is empty); plug one in, or use "
                        "--keyboard / --script FILE"
                    )
                device = found[0]
            try:
                fd = os.open(device, os.O_RDONLY | os.O_NONBLOCK)
            except OSError as exc:
                raise RpgkitError(f"cannot open gamepad {device}: {exc.strerror}") from None
        else:
            os.set_blocking(fd, False)
        self.fd = fd
        self._buf = b""

    def poll(self, t: float) -> ControlCommand:
        while True:
            try:
                data = os.read(self.fd, JS_EVENT.size * 32)
            except BlockingIOError:
                break
            except OSError:
                self.mapper._estop = True
                break
            if not data:  # end of file: the device went away
                self.mapper._estop = True
                break
            self._buf += data
            n = len(self._buf) // JS_EVENT.size * JS_EVENT.size
            for _, value, kind, number in JS_EVENT.iter_unpack(self._buf[:n]):
                self.mapper.event(value, kind, number)
            self._buf = self._buf[n:]
        return self.mapper.command()

    def close(self) -> None:
        if self._own_fd:
            os.close(self.fd)
