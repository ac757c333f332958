"""Files and folders: read, retarget, write motion + report (+ preview); folders in parallel, resumable."""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from rpgkit.atomic import write_text_atomic
from rpgkit.errors import RpgkitError
from rpgkit.human.io import SUFFIXES, read_human_motion
from rpgkit.procs import die_with_parent
from rpgkit.retarget.config import RetargetConfig
from rpgkit.retarget.pipeline import RetargetResult, retarget_clip, skill_from_path


@dataclass(frozen=True)
class ReadOptions:
    """How to read the human files (see :func:`rpgkit.human.read_human_motion`)."""

    fmt: str = "auto"
    height: float | None = None
    body_model: str | None = None
    bvh_preset: str = "auto"
    bvh_map: tuple[tuple[str, str], ...] | None = None


def write_json(path: Path, data: dict) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def retarget_file(src: str | Path, out: str | Path, cfg: RetargetConfig, read: ReadOptions = ReadOptions(),
                  skill: str | None = None, report: str | Path | None = None, preview: str | Path | None = None,
                  progress=None) -> RetargetResult:
    """Retarget one file to ``out`` (.npz robot motion); optionally a JSON report and an mp4 preview."""
    src = Path(src)
    clip = read_human_motion(src, read.fmt, height=read.height, body_model=read.body_model,
                             bvh_preset=read.bvh_preset, bvh_map=dict(read.bvh_map) if read.bvh_map else None)
    result = retarget_clip(clip, cfg, skill=skill or skill_from_path(src), progress=progress)
    result.motion.save(out)
    if report is not None:
        write_json(Path(report), result.report)  # exactly the issue-3 keys
    if preview is not None:
        from rpgkit.retarget.preview import write_preview

        write_preview(preview, result.motion, clip)
    return result


def find_inputs(folder: Path) -> list[Path]:
    """Human motion files under ``folder`` (recursive), sorted."""
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in SUFFIXES
                  and not p.name.startswith("."))


def _job(args) -> tuple[str, dict | None, str | None]:
    src, out, cfg, read, skill = args
    try:
        res = retarget_file(src, out, cfg, read, skill)
        return str(src), res.report, None
    except RpgkitError as exc:
        return str(src), None, str(exc)


def retarget_folder(src: Path, out: Path, cfg: RetargetConfig, read: ReadOptions = ReadOptions(),
                    skill: str | None = None, workers: int = 1, overwrite: bool = False,
                    report: Path | None = None, on_done=None) -> dict[str, dict]:
    """Every human file under ``src`` -> ``out/<same relative path>.npz``, ``workers`` processes.

    Outputs that already exist are skipped unless ``overwrite`` (so an interrupted run resumes).
    ``on_done(path, report_or_None, error_or_None, done, total)`` is called as files finish.
    Returns {input path: report or {"error": message}}; ``report`` also gets that as JSON.
    """
    files = find_inputs(src)
    if not files:
        raise RpgkitError(f"{src}: no human motion files ({', '.join(SUFFIXES)}) found")
    jobs = []
    results: dict[str, dict] = {}
    for f in files:
        dst = out / f.relative_to(src).with_suffix(".npz")
        if dst.exists() and not overwrite:
            results[str(f)] = {"skipped": "output exists", "output": str(dst)}
            continue
        jobs.append((f, dst, cfg, read, skill))
    total, done = len(jobs), 0
    if workers <= 1:
        it = map(_job, jobs)
        pool = None
    else:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent)  # no orphans on kill -9
        it = (fut.result() for fut in as_completed([pool.submit(_job, j) for j in jobs]))
    try:
        for path, rep, err in it:
            done += 1
            results[path] = rep if rep is not None else {"error": err}
            if on_done is not None:
                on_done(path, rep, err, done, total)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)  # on Ctrl-C: queued files are dropped, running ones finish
    if report is not None:
        write_json(report, results)
    return results
