"""Command sources: scripted timeline, keyboard mapper, Linux joystick reader (through a pipe)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from rpgkit.deploy.commands import (
    JS_EVENT,
    JS_EVENT_AXIS,
    JS_EVENT_BUTTON,
    JS_EVENT_INIT,
    CommandFileError,
    GamepadMapper,
    KeyboardMapper,
    LinuxJoystick,
    ScriptedTimeline,
)
from rpgkit.errors import UnknownNameError

REPO = Path(__file__).resolve().parents[1]
SKILLS = ("jump", "punch", "sword", "kick")


def test_shipped_combo_plays_the_papers_sequence():
    tl = ScriptedTimeline.load(REPO / "datasets/samples/combo.yaml")
    assert tl.skills == SKILLS
    tl.check_skills(SKILLS)
    assert tl.poll(0.5).skill is None
    assert tl.poll(1.0).skill == "jump"
    assert tl.poll(3.49).skill == "jump" and tl.poll(3.5).skill == "punch"
    assert tl.poll(10.0).skill == "kick"
    assert tl.poll(13.0).skill is None and tl.poll(13.0).lin_vel == (0.0, 0.0)
    assert tl.poll(14.0).lin_vel == (0.3, 0.0)
    assert not tl.poll(15.9).quit and tl.poll(16.0).quit


def test_timeline_errors_name_file_entry_and_expectation(tmp_path):
    bad = tmp_path / "bad.yaml"
    cases = {
        "events: []": "non-empty list",
        "events: [{hold: jump}]": r"events\[0\].*'at'",
        "events: [{at: 1, hold: jump}, {at: 0.5, release: true}]": r"events\[1\].*not after",
        "events: [{at: 0, dance: true}]": "exactly one action",
        "events: [{at: 0, walk: [1, 2]}]": "forward m/s",
        "events: [{at: 0, hold: jump}]\nduration: -1": "duration",
        "events: [{at: 0, hold: [": "not valid YAML",
    }
    for text, pattern in cases.items():
        bad.write_text(text)
        with pytest.raises(CommandFileError, match=pattern) as info:
            ScriptedTimeline.load(bad)
        assert str(bad) in str(info.value)
    tl = ScriptedTimeline.from_dict({"events": [{"at": 0, "hold": "uppercut"}]})
    with pytest.raises(UnknownNameError, match="valid skill"):
        tl.check_skills(SKILLS)


def test_keyboard_hold_by_autorepeat_and_switch():
    kb = KeyboardMapper(SKILLS, hold_timeout=0.6)
    assert kb.command(0.0).skill is None
    kb.key(0.0, "2")  # punch pressed
    assert kb.command(0.3).skill == "punch"
    for t in (0.5, 0.53, 0.56):  # auto-repeat keeps it held
        kb.key(t, "2")
    assert kb.command(1.0).skill == "punch"
    kb.key(1.0, "4")  # another key switches at once
    assert kb.command(1.01).skill == "kick"
    assert kb.command(1.7).skill is None  # both released (no repeats) -> locomotion
    kb.key(2.0, "w")
    kb.key(2.0, "w")
    kb.key(2.0, "q")
    c = kb.command(2.0)
    assert c.lin_vel == (0.2, 0.0) and c.yaw_rate == pytest.approx(0.2)
    kb.key(2.1, " ")
    assert kb.command(2.1).lin_vel == (0.0, 0.0)
    kb.key(2.2, "1")
    kb.key(2.3, "x")
    c = kb.command(2.3)
    assert c.estop and c.skill is None
    kb.key(2.4, "\x03")
    assert kb.command(2.4).quit


def test_keyboard_toggle_mode():
    kb = KeyboardMapper(SKILLS, toggle=True)
    kb.key(0.0, "3")
    assert kb.command(5.0).skill == "sword"
    kb.key(5.0, "3")
    assert kb.command(5.0).skill is None
    kb.key(6.0, "9")  # no ninth skill: ignored
    assert kb.command(6.0).skill is None


def _js(value: int, kind: int, number: int, ms: int = 0) -> bytes:
    return JS_EVENT.pack(ms, value, kind, number)


def test_gamepad_buttons_hold_release_and_most_recent_wins():
    pad = GamepadMapper(SKILLS)
    pad.event(1, JS_EVENT_BUTTON, 0)
    assert pad.command().skill == "jump"
    pad.event(1, JS_EVENT_BUTTON, 1)
    assert pad.command().skill == "punch"
    pad.event(0, JS_EVENT_BUTTON, 1)  # release punch while jump still held
    assert pad.command().skill == "jump"
    pad.event(0, JS_EVENT_BUTTON, 0)
    assert pad.command().skill is None
    pad.event(-32767, JS_EVENT_AXIS, 1)  # left stick full up = forward
    pad.event(2000, JS_EVENT_AXIS | JS_EVENT_INIT, 3)  # inside the deadzone
    c = pad.command()
    assert c.lin_vel[0] == pytest.approx(0.8) and c.yaw_rate == 0.0
    pad.event(1, JS_EVENT_BUTTON, 6)
    assert pad.command().estop


def test_linux_joystick_reads_js_events_from_a_descriptor():
    r, w = os.pipe()
    js = LinuxJoystick(GamepadMapper(SKILLS), fd=r)
    try:
        assert js.poll(0.0).skill is None  # nothing written yet: non-blocking
        os.write(w, _js(1, JS_EVENT_BUTTON, 3) + _js(16000, JS_EVENT_AXIS, 0)[:5])  # one and a half events
        assert js.poll(0.02).skill == "kick"
        os.write(w, _js(16000, JS_EVENT_AXIS, 0)[5:])
        assert js.poll(0.04).lin_vel[1] < 0  # stick right = move right
        os.close(w)  # the pad goes away: latched e-stop, skill dropped
        c = js.poll(0.06)
        assert c.estop and c.skill is None
    finally:
        js.close()
        os.close(r)
