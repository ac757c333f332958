"""rpgkit's retargeter vs ASAP's PHC output on every ASAP SMPL clip, scored by the same report.

For each clip in ``$RPGKIT_DATA/asap/smpl`` we retarget the SMPL clip and import ASAP's PHC result of
the same clip (``asap/g1/*.pkl``) with ``rpgkit.motionlib.io.import_motion``. Both are scored by
``rpgkit.retarget.quality_report`` against the same scaled human targets and the same human contact
labels. PHC does not scale the root path the way we do and sits in another world origin, so position
error is given twice: ``pos_err`` after removing the mean horizontal offset (``align_xy``), and
``local_err``: keypoints relative to the pelvis, which no root-path convention affects.

Prints a table; writes ``benchmarks/results/retarget_vs_phc.json``. Usage::

    .venv/bin/python benchmarks/retarget_vs_phc.py
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from rpgkit.human import read_human_motion
from rpgkit.motionlib.io import import_motion
from rpgkit.retarget import RetargetConfig, quality_report, retarget_clip
from rpgkit.retarget.correspondence import KEYPOINT_NAMES, SCORED
from rpgkit.retarget.metrics import trajectory_geometry

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("RPGKIT_DATA", REPO.parent / "shared" / "data"))
COMPARED = ("pos_err_mean_mm", "local_err_mean_mm", "foot_slide_frac", "penetration_frac", "penetration_max_mm",
            "float_frac", "joint_limit_violations", "self_collision_frames", "max_joint_vel", "max_joint_acc")


def local_error_mm(motion, targets) -> float:
    """Mean distance [mm] of the scored keypoints to their targets, both taken relative to the pelvis."""
    kp = trajectory_geometry(motion)["keypoints"]
    sel = [KEYPOINT_NAMES.index(k) for k in SCORED if k != "pelvis"]
    p = KEYPOINT_NAMES.index("pelvis")
    n = min(len(kp), len(targets.pos))
    a = kp[:n, sel] - kp[:n, p:p + 1]
    b = targets.pos[:n, sel] - targets.pos[:n, p:p + 1]
    return round(float(np.linalg.norm(a - b, axis=-1).mean()) * 1000, 1)


def main() -> int:
    clips = sorted((DATA / "asap/smpl").glob("*.npz"))
    if not clips:
        print(f"no ASAP SMPL clips under {DATA} (set RPGKIT_DATA)")
        return 1
    cfg = RetargetConfig()
    rows = {}
    for path in clips:
        clip = read_human_motion(path)
        ours = retarget_clip(clip, cfg)
        phc = import_motion(DATA / f"asap/g1/0-motions_raw_tairantestbed_smpl_{path.stem}.pkl")
        contact = ours.human_contact
        r_ours = quality_report(ours.motion, targets=ours.targets, contact=contact, seconds=ours.seconds,
                                align_xy=True)
        r_phc = quality_report(phc, targets=ours.targets, contact=contact, align_xy=True)
        r_ours["local_err_mean_mm"] = local_error_mm(ours.motion, ours.targets)
        r_phc["local_err_mean_mm"] = local_error_mm(phc, ours.targets)
        rows[path.stem] = {"rpgkit": r_ours, "phc": r_phc}

    table = Table(title="rpgkit retarget vs ASAP PHC (same report, same targets and contacts)")
    table.add_column("clip")
    table.add_column("method")
    for k in COMPARED:
        table.add_column(k.replace("_", " "), justify="right")
    for name, r in rows.items():
        short = name.replace("video_", "").replace("_level1_filter_amass", "")
        for method in ("rpgkit", "phc"):
            table.add_row(short if method == "rpgkit" else "", method, *[str(r[method][k]) for k in COMPARED])
    Console(width=200).print(table)

    # No worse than PHC on sliding, penetration and floating, on every clip.
    verdict = {}
    for name, r in rows.items():
        verdict[name] = all(r["rpgkit"][k] <= r["phc"][k] + 1e-9 for k in
                            ("foot_slide_frac", "penetration_frac", "float_frac"))
    print("rpgkit no worse than PHC on slide/penetration/float:", verdict)
    out = REPO / "benchmarks/results/retarget_vs_phc.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"clips": rows, "no_worse_than_phc": verdict}, indent=2) + "\n")
    print(f"wrote {out.relative_to(REPO)}")
    return 0 if all(verdict.values()) else 2


if __name__ == "__main__":
    sys.exit(main())
