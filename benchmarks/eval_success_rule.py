"""The evidence behind the success rule's threshold: trackers vs stand-still and PD-only controls.

ASAP's released kick and jump_forward experts on their own clips (they should pass), the same experts
frozen at their clip's first frame (``frozen:``: they stand, they should fail without falling), and
the ``hold`` / ``zero`` policies on punch, kick and jump clips (they should fail). For each rollout it
prints the largest 0.5 s mean of the torso/end-effector error (what ``--track-limit`` is compared
with), the outcome and the joint- and body-space errors side by side: joint error alone does not tell
standing from tracking, body error does.

    .venv/bin/python benchmarks/eval_success_rule.py
writes benchmarks/results/eval_success_rule.{json,md}.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

from rpgkit.atomic import write_text_atomic
from rpgkit.eval import metrics
from rpgkit.eval.evaluate import Method, Skill, evaluate, parse_method

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
CLIP = "asap/g1/0-motions_raw_tairantestbed_smpl_video_{}_level1_filter_amass.pkl"
ASAP = "asap:" + str(DATA / "asap/policies/mimic_{}_level1.onnx")
COLUMNS = ("success", "survived", "lost_tracking", "max_tracking_error", "E_gmpbpe", "E_mpbpe", "E_mpjpe",
           "E_jpe_norm")


def main() -> None:
    asap_skills = [Skill("kick", DATA / CLIP.format("kick")), Skill("jump_forward", DATA / CLIP.format("jump_forward"))]
    names = [s.name for s in asap_skills]
    experts = ",".join(ASAP.format(n) for n in ("kick", "jump_forward"))
    frozen = ",".join("frozen:" + ASAP.format(n) for n in ("kick", "jump_forward"))
    runs = [
        (asap_skills, [parse_method(f"asap={experts}", names), parse_method(f"asap_frozen={frozen}", names),
                       parse_method("hold=hold", names), parse_method("zero=zero", names)]),
        ([Skill("punch", DATA / "pbhc/Hooks_punch.pkl")], [parse_method("hold=hold", ["punch"]),
                                                          parse_method("zero=zero", ["punch"])]),
    ]
    rows: dict = {}
    for skills, methods in runs:
        ev = evaluate(methods, skills, ("tracking",), keep_rollouts=False)
        for m in methods:
            assert isinstance(m, Method)
            for s in skills:
                rows.setdefault(m.name, {})[s.name] = ev.tracking[m.name][s.name]
    rule = metrics.SuccessRule()
    lines = ["| policy | clip | " + " | ".join(COLUMNS) + " |", "|---|---|" + "---:|" * len(COLUMNS)]
    for m, per in rows.items():
        for s, v in per.items():
            lines.append(f"| {m} | {s} | " + " | ".join(f"{v[k]:.3f}" if v[k] is not None else "-" for k in COLUMNS)
                         + " |")
    load = subprocess.run(["uptime"], check=False, capture_output=True, text=True).stdout.strip()
    text = (f"Success rule: limit {rule.limit} m on the trailing {rule.window} s mean of the worst error of "
            f"{', '.join(rule.points)} (max_tracking_error [m]; E_gmpbpe/E_mpbpe [mm], "
            "E_mpjpe/E_jpe_norm [rad]).\n\n"
            + "\n".join(lines) + f"\n\nuptime: {load}\n")
    print(text)
    out = REPO / "benchmarks/results/eval_success_rule"
    write_text_atomic(out.with_suffix(".md"), text)
    write_text_atomic(out.with_suffix(".json"), json.dumps({"rule": {"limit": rule.limit, "window": rule.window},
                                                            "rows": rows, "uptime": load}, indent=2) + "\n")
    print(f"wrote {out}.md / .json")


if __name__ == "__main__":
    main()
