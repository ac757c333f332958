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
    for m in _read_manifest(manifest):
        t0 = time.perf_counter()
        _, rep = clean_feet(replace(m))
        rep["seconds"] = round(time.perf_counter() - t0, 2)
        rep["source"] = Path(m.source).name
        out["clips"][m.skill] = rep
        f = rep["feet"]
        print(m.skill, rep["seconds"], "s", {k: (round(v["skate_contact_m"]["before"], 3),
                                                round(v["skate_contact_m"]["after"], 4)) for k, v in f.items()},
              rep["ik_residual"])
    path = REPO / "benchmarks/results/foot_clean.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print("wrote", path)


if __name__ == "__main__":
    main()
