"""Tables I-III from a tiny result, and ``rpgkit eval`` end to end on synthetic clips (JSON layout)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rich.console import Console
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.errors import RpgkitError
from rpgkit.eval import tables
from rpgkit.eval.evaluate import load_skills, parse_method, skill_name_from_path
from rpgkit.motionlib import RobotMotion
from rpgkit.robot import load_robot

TINY = {
    "tracking": {
        "baseline": {"jump": {"E_mpjpe": 0.1492, "E_mpjae": 34.6, "E_mpjve": 1.6895, "E_rootpe": 0.1521,
                              "E_rootre": 1.52, "E_rootve": 0.2915, "E_gmpbpe": 152.1, "E_mpbpe": 61.0,
                              "success": 1.0}},
        "RPG": {"jump": {"E_mpjpe": 0.1594, "E_mpjae": 38.2, "E_mpjve": 1.8231, "E_rootpe": 0.1387,
                         "E_rootre": 1.39, "E_rootve": 0.3342, "E_gmpbpe": 138.7, "E_mpbpe": 64.0,
                         "success": 0.0}},
    },
    "success": {"baseline": {"jump": {"jump": 0.25, "kick": 0.05}}, "RPG": {"jump": {"jump": 0.70, "kick": 0.75}}},
    "smoothness": {"baseline": {"jump": {"jump": 1.852, "kick": 1.7633}}, "RPG": {"jump": {"jump": 1.5235,
                                                                                          "kick": None}}},
    "n": 20, "seed": 0, "sim_dt": 0.001,
}


def _text(table) -> str:
    console = Console(width=200, record=True)
    console.print(table)
    return console.export_text()


def test_tracking_table_layout_and_best_values():
    text = _text(tables.rich_table(TINY, "tracking"))
    assert "Table I" in text and "Motions" in text and "Experiments" in text
    for key in ("E_mpjpe", "E_mpjae", "E_mpjve", "E_rootpe", "E_rootre", "E_rootve", "E_gmpbpe", "E_mpbpe",
                "success"):
        assert key in text
    assert "0.1492" in text and "0.1594" in text
    md = tables.markdown_table(TINY, "tracking")
    assert "E_mpjpe [rad] | E_mpjae [rad/s^2] | E_mpjve [rad/s] | E_rootpe [m] | E_rootre [deg]" in md
    assert "E_rootve [m/s] | E_gmpbpe [mm] | E_mpbpe [mm] | success [fraction] |" in md
    assert "| jump | baseline | **0.1492** |" in md  # lower error is better
    assert "| | RPG | 0.1594 |" in md.replace("|  |", "| |")
    assert "**138.7** | 64.00 | 0.00 |" in md  # body error: lower is better; success: higher is better
    assert "success_perturbed" not in md
    perturbed = {**TINY, "tracking": {m: {s: {**v, "success_perturbed": 0.5} for s, v in rows.items()}
                                      for m, rows in TINY["tracking"].items()}}
    assert "success_perturbed [fraction] |" in tables.markdown_table(perturbed, "tracking")


def test_transition_tables_layout():
    succ = tables.markdown_table(TINY, "success")
    assert "E_succ,20" in succ and "| Start (a) |" in succ
    assert "| jump | baseline | 0.25 | 0.05 |" in succ
    assert "**0.70** | **0.75**" in succ  # higher success is better
    smooth = tables.markdown_table(TINY, "smoothness")
    assert "**1.5235**" in smooth and "| - |" in smooth  # missing value shown as '-'
    text = _text(tables.rich_table(TINY, "smoothness"))
    assert "Table III" in text and "kick" in text
    report = tables.markdown_report(TINY)
    assert report.count("**Table") == 3 and "sim_dt 0.001" in report
    both = {**TINY, "success_perturbed": {"baseline": {"jump": {"jump": 0.1, "kick": 0.0}}}}
    assert tables.available_tables(both) == ["tracking", "success", "success_perturbed", "smoothness"]
    assert "**Table II with --perturb" in tables.markdown_report(both)


def _write_clip(path, seconds=1.0, fps=50.0):
    robot = load_robot("g1_23dof")
    T = int(seconds * fps) + 1
    root = np.tile([0.0, 0.0, 0.8], (T, 1))
    m = RobotMotion(fps, "g1_23dof", robot.joint_names, np.tile(robot.default_joint_pos, (T, 1)), root,
                    np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)), skill=path.stem)
    return m.save(path)


def test_skills_and_methods_parsing(tmp_path):
    a, b = _write_clip(tmp_path / "stand_a.npz"), _write_clip(tmp_path / "stand_b.npz")
    (tmp_path / "m.yaml").write_text(f"skills:\n  - {{name: B, motion: {b.name}}}\n  - {{motion: {a}}}\n")
    skills = load_skills(tmp_path / "m.yaml")
    assert [s.name for s in skills] == ["B", "stand_a"]
    assert [s.name for s in load_skills(tmp_path)] == ["stand_a", "stand_b"]
    (tmp_path / "train.yaml").write_text(f"motions:\n  - {{file: {b.name}, skill: kick}}\n  - {a.name}\n")
    assert [s.name for s in load_skills(tmp_path / "train.yaml")] == ["kick", "stand_a"]  # rpgkit train format
    assert skill_name_from_path(tmp_path / "0-motions_raw_x_video_kick_level1_filter_amass.pkl") == "kick_level1"
    with pytest.raises(RpgkitError, match="one per skill"):
        parse_method("m=zero,zero,zero", 2)
    with pytest.raises(RpgkitError, match="NAME=POLICY"):
        parse_method("zero", 2)
    (tmp_path / "bad.yaml").write_text("skills:\n  - {motion: nowhere.npz}\n")
    with pytest.raises(RpgkitError, match=r"skills\[0\].motion"):
        load_skills(tmp_path / "bad.yaml")


def test_cli_all_tables_json_md_plots(tmp_path):
    _write_clip(tmp_path / "clips" / "stand.npz", seconds=1.2)
    _write_clip(tmp_path / "clips" / "wait.npz", seconds=1.2)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, [
        "eval", "--method", "hold=hold", "--method", "zero=zero,zero", "--motions", str(tmp_path / "clips"),
        "--table", "all", "--n", "2", "--workers", "1", "--sim-dt", "0.005", "--json", str(out / "r.json"),
        "--md", str(out / "r.md"),
    ])
    assert res.exit_code == 0, res.output
    assert "Table I" in res.output and "Table II" in res.output and "Table III" in res.output
    r = json.loads((out / "r.json").read_text())
    assert set(r) >= {"tracking", "success", "smoothness", "n", "seed", "sim_dt"}
    assert r["n"] == 2 and r["sim_dt"] == 0.005 and r["seed"] == 0
    assert set(r["tracking"]["hold"]["stand"]) == {"E_mpjpe", "E_mpjae", "E_mpjve", "E_rootpe", "E_rootre",
                                                   "E_rootve", "E_gmpbpe", "E_mpbpe", "E_jpe_norm", "success",
                                                   "survived", "lost_tracking", "fail_time", "max_tracking_error"}
    assert set(r["units"]) >= set(r["tracking"]["hold"]["stand"]) - {"fail_time"}
    assert r["success_rule"] == {"limit": 0.35, "window": 0.5, "settle": 0.5, "points": [
        "torso_link", "left_ankle_roll_link", "right_ankle_roll_link", "left_hand_link", "right_hand_link"]}
    assert r["tracking"]["hold"]["stand"]["success"] == 1.0
    assert r["tracking"]["zero"]["stand"]["success"] == 0.0  # ASAP gains, no balance: falls
    assert r["success"]["hold"]["stand"]["wait"] == 1.0 and r["success"]["zero"]["wait"]["stand"] == 0.0
    zero = r["transitions"]["zero"]["wait"]["stand"]
    assert {k: zero[k] for k in ("success", "survived", "lost_tracking", "n")} == {
        "success": 0.0, "survived": 0.0, "lost_tracking": 0.0, "n": 2}
    # per trial: its switch time in the window of wait's clip, and a fall after it (zero actions fall)
    assert len(zero["trials"]) == 2
    for t in zero["trials"]:
        assert 0.2 * 1.2 - 0.02 <= t["switch_time"] <= 0.8 * 1.2 + 0.02 and t["success"] == t["survived"] == 0.0
        assert t["fail_time"] is not None and t["fail_time"] > 0
    assert isinstance(r["smoothness"]["hold"]["wait"]["stand"], float)
    assert "**Table II" in (out / "r.md").read_text()
    res = CliRunner().invoke(app, ["eval", "--method", "hold=hold", "--motions", str(tmp_path / "clips" / "stand.npz"),
                                   "--plots", str(out / "plots")])
    assert res.exit_code == 0, res.output
    assert (out / "plots" / "tracking_hold_stand.png").stat().st_size > 10_000


def test_cli_errors_are_one_line(tmp_path):
    res = CliRunner().invoke(app, ["eval", "--method", "x=zero", "--motions", str(tmp_path / "none.npz")])
    assert res.exit_code == 2 and "error:" in res.output and "Traceback" not in res.output
    _write_clip(tmp_path / "s.npz")
    res = CliRunner().invoke(app, ["eval", "--method", "x=zero", "--motions", str(tmp_path / "s.npz"),
                                   "--table", "nope"])
    assert res.exit_code == 2 and "valid tables" in res.output


def test_evaluation_resumes_from_its_cache(tmp_path):
    from rpgkit.eval.evaluate import Method, evaluate
    from rpgkit.policy.interface import ReferenceHoldPolicy

    _write_clip(tmp_path / "a.npz", seconds=0.8)
    _write_clip(tmp_path / "b.npz", seconds=0.8)
    skills = load_skills(tmp_path)
    cache = tmp_path / "r.partial.json"
    first = evaluate([Method("hold", ReferenceHoldPolicy(), ("hold",))], skills, ("tracking", "success"),
                     n=2, cache_path=cache)
    assert cache.is_file()

    class _MustNotRun(ReferenceHoldPolicy):
        def act(self, inp):
            raise AssertionError("a cached rollout was simulated again")

    again = evaluate([Method("hold", _MustNotRun(), ("hold",))], skills, ("tracking", "success"), n=2,
                     cache_path=cache)
    assert again.to_json()["tracking"] == first.to_json()["tracking"]
    assert again.to_json()["success"] == first.to_json()["success"] == {"hold": {"a": {"a": 1.0, "b": 1.0},
                                                                                "b": {"a": 1.0, "b": 1.0}}}
    # Other settings: the cache is not used.
    with pytest.raises(AssertionError, match="simulated again"):
        evaluate([Method("hold", _MustNotRun(), ("hold",))], skills, ("tracking",), n=3, cache_path=cache)


def test_video_records_transitions_without_tracking(tmp_path):
    from rpgkit.eval.evaluate import Method, evaluate
    from rpgkit.policy.interface import ReferenceHoldPolicy

    _write_clip(tmp_path / "a.npz", seconds=0.4)
    _write_clip(tmp_path / "b.npz", seconds=0.4)
    labels, steps = [], []

    def factory(label):
        labels.append(label)
        return lambda model, data, step: steps.append(step)

    evaluate([Method("hold", ReferenceHoldPolicy(), ("hold",))], load_skills(tmp_path), ("success",), n=2,
             recorder_factory=factory)
    assert labels == ["hold a -> a", "hold a -> b", "hold b -> a", "hold b -> b"]  # first trial of each pair
    assert len(steps) > 4 * 20


def test_worker_processes_give_the_same_results_as_the_single_world_loop(tmp_path):
    from rpgkit.eval.evaluate import Method, evaluate
    from rpgkit.policy.interface import ReferenceHoldPolicy, ZeroActionPolicy

    _write_clip(tmp_path / "a.npz", seconds=0.6)
    _write_clip(tmp_path / "b.npz", seconds=0.6)
    skills = load_skills(tmp_path)
    methods = [Method("hold", ReferenceHoldPolicy(), ("hold",)), Method("zero", ZeroActionPolicy(), ("zero",))]
    kw = {"tables": ("tracking", "success", "smoothness"), "n": 2}
    serial = evaluate(methods, skills, workers=1, **kw)
    parallel = evaluate(methods, skills, workers=2, **kw)
    assert parallel.to_json() == serial.to_json()
    tracking = serial.to_json()["tracking"]
    assert tracking["zero"]["a"]["E_mpjpe"] != tracking["hold"]["a"]["E_mpjpe"]  # two different policies ran
    assert set(parallel.rollouts) == set(serial.rollouts)  # the first trials come back for plots


def test_perturbed_success_is_reported_and_reproducible(tmp_path):
    from rpgkit.eval.evaluate import Method, evaluate
    from rpgkit.eval.perturb import PerturbConfig
    from rpgkit.policy.interface import ReferenceHoldPolicy

    _write_clip(tmp_path / "a.npz", seconds=0.6)
    skills = load_skills(tmp_path)
    methods = [Method("hold", ReferenceHoldPolicy(), ("hold",))]
    kw = {"tables": ("tracking", "success"), "n": 2, "perturb": PerturbConfig(push_interval=(0.2, 0.3)),
          "keep_rollouts": False}
    first, again = evaluate(methods, skills, **kw).to_json(), evaluate(methods, skills, **kw).to_json()
    assert first == again  # seeded: two runs give the same tables
    assert first["tracking"]["hold"]["a"]["success_perturbed"] in (0.0, 0.5, 1.0)
    assert first["tracking_perturbed"]["hold"]["a"]["n"] == 2
    assert first["transitions_perturbed"]["hold"]["a"]["a"]["n"] == 2 and "success_perturbed" in first
    assert first["perturb"]["control_delay"] == 0.02
    # The perturbed rollouts differ from the nominal one (noise, delay, pushes).
    nominal = first["tracking"]["hold"]["a"]["E_mpjpe"]
    assert first["tracking_perturbed"]["hold"]["a"]["E_mpjpe"] != pytest.approx(nominal, rel=1e-3)
