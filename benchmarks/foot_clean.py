"""Foot-skate cleaning of the rpg_fight clips: before/after report per clip -> benchmarks/results/foot_clean.json.

Run: ``python benchmarks/foot_clean.py`` (RPGKIT_DATA or ../shared/data; about 30 s on one core).
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

from rpgkit.motionlib.feet import clean_feet
from rpgkit.motionlib.motion_lib import _read_manifest

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    manifest = REPO / "datasets/manifests/rpg_fight.yaml"
    out = {"manifest": str(manifest.relative_to(REPO)), "host": platform.node(),
           "load_avg_1min": os.getloadavg()[0], "clips": {}}
    import yaml

    files = [Path(e["file"]).name for e in yaml.safe_load(manifest.read_text())["motions"]]
    for m, file in zip(_read_manifest(manifest), files, strict=True):
        t0 = time.perf_counter()
        _, rep = clean_feet(replace(m))
        rep["seconds"] = round(time.perf_counter() - t0, 2)
        rep["source"] = file
        out["clips"][m.skill] = rep
        f = rep["feet"]
        print(m.skill, rep["seconds"], "s", {k: (round(v["skate_contact_m"]["before"], 3),
                                                round(v["skate_contact_m"]["after"], 4)) for k, v in f.items()},
              rep["ik_residual"])
    path = REPO / "benchmarks/results/foot_clean.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    (REPO / "benchmarks/results/foot_clean.md").write_text(_table(out))
    print("wrote", path, "and foot_clean.md")


def _table(out: dict) -> str:
    rows = ["| clip | frames | contact runs / swings (L; R) | travel in contact [m] (L; R) | low-band travel [m] "
            "(L; R) | max stance tilt [deg] (L; R) | max stance height above floor [mm] | IK miss contact / swing "
            "[mm, deg] | peak leg joint speed [rad/s] | time [s] |",
            "|---|---:|---|---|---|---|---:|---|---|---:|"]
    for skill, r in out["clips"].items():
        f = [r["feet"][s] for s in ("left", "right")]

        def pair(key, fmt, f=f):
            return "; ".join(f"{x[key]['before']:{fmt}} -> {x[key]['after']:{fmt}}" for x in f)

        ik = r["ik_residual"]
        rows.append(
            f"| {skill} ({r['source']}) | {r['frames']} | {f[0]['contact_runs']}/{f[0]['swings']}; "
            f"{f[1]['contact_runs']}/{f[1]['swings']} | {pair('skate_contact_m', '.3f')} | "
            f"{pair('skate_low_m', '.2f')} | "
            f"{pair('contact_tilt_deg_max', '.0f')} | {max(x['contact_above_ground_mm_max'] for x in f):.0f} | "
            f"{ik['contact']['pos_mm']:.2f}, {ik['contact']['rot_deg']:.2f} / {ik['swing']['pos_mm']:.2f}, "
            f"{ik['swing']['rot_deg']:.1f} | {r['peak_leg_joint_speed']['before']['rad_s']:.1f} -> "
            f"{r['peak_leg_joint_speed']['after']['rad_s']:.1f} ({r['peak_leg_joint_speed']['after']['joint']}) | "
            f"{r['seconds']:.1f} |")
    head = (f"# Foot-skate cleaning of the rpg_fight clips (`benchmarks/foot_clean.py`)\n\n"
            f"`rpgkit.motionlib.feet.clean_feet` with its default config on each clip of `{out['manifest']}` as stored "
            f"(before grounding; grounding only shifts z). 1-minute load average {out['load_avg_1min']:.1f} on the "
            f"2-core machine (a training job running), so times are upper bounds. Travel in contact: horizontal "
            f"ankle travel while the foot is detected standing; low-band travel: while the ankle is within 3 cm of "
            f"its lowest height (the issue's skate.py measure, here on the clip's own frames). Per-field meaning: "
            f"docs/training.md, \"Reference feasibility: sliding feet\"; all numbers: foot_clean.json.\n\n")
    return head + "\n".join(rows) + "\n"


if __name__ == "__main__":
    main()
