"""A multi-expert run's state as one consistent snapshot: write every file, then switch one pointer.

``save_snapshot`` writes each expert's ``experts/<skill>/model_<it>.pt`` first, then ``runner_state.pt``
(atomically; it names those files and the iteration: the pointer), and only then the convenience copies
``latest.pt`` / ``policy.pt``. A kill at any moment leaves the previous snapshot intact, because the
pointer still names its files. ``load_snapshot`` reads the pointer and checks that every expert file
it names holds that iteration, so a mix of iterations is refused instead of resumed.
"""

from __future__ import annotations

import contextlib
import csv
import signal
import threading
from pathlib import Path

from rpgkit.atomic import atomic_path
from rpgkit.errors import Interrupted, RpgkitError
from rpgkit.safe_load import load_checkpoint

STATE_FILE = "runner_state.pt"


def save_snapshot(run_dir: Path, checkpoints: dict[str, dict], state: dict, iteration: int) -> None:
    """Write the experts' ``checkpoints`` ({skill: dict}) and the runner ``state`` of ``iteration``."""
    from rpgkit.policy.checkpoint import atomic_torch_save, write_policy_file

    files = {}
    for skill, ck in checkpoints.items():
        f = run_dir / "experts" / skill / f"model_{iteration}.pt"
        atomic_torch_save(ck, f)
        files[skill] = str(f.relative_to(run_dir))
    atomic_torch_save({**state, "iteration": iteration, "snapshot": files}, run_dir / STATE_FILE)  # the switch
    for skill, ck in checkpoints.items():
        d = run_dir / "experts" / skill
        atomic_torch_save(ck, d / "latest.pt")
        write_policy_file(ck, d / "policy.pt")


def load_snapshot(run_dir: Path, skills: list[str] | tuple[str, ...]) -> tuple[dict, dict[str, dict]]:
    """``(runner state, {skill: checkpoint})`` of the run's last complete snapshot, checked for consistency."""
    state_path = run_dir / STATE_FILE
    if not state_path.is_file():
        raise RpgkitError(f"--resume: {state_path} not found (nothing to resume in {run_dir})")
    st = load_checkpoint(state_path, "runner state")
    it = st.get("iteration")
    files = st.get("snapshot") or {s: f"experts/{s}/latest.pt" for s in skills}  # runs saved before snapshots
    missing = [s for s in skills if s not in files]
    if missing:
        raise RpgkitError(f"--resume: {state_path} has no snapshot of skills {missing}; its skills: {sorted(files)}")
    cks = {}
    for skill in skills:
        p = run_dir / files[skill]
        if not p.is_file() and (run_dir / "experts" / skill / "latest.pt").is_file():
            # A committed snapshot keeps latest.pt, not the model_<it>.pt it was written as (git ignores those);
            # the iteration check below still guarantees it is the same snapshot.
            p = run_dir / "experts" / skill / "latest.pt"
        if not p.is_file():
            raise RpgkitError(f"--resume: {p} not found; the snapshot of iteration {it} is incomplete")
        ck = load_checkpoint(p, "expert checkpoint")
        if ck.get("iteration") != it:
            raise RpgkitError(f"--resume: {p} holds iteration {ck.get('iteration')}, the run state {it}: the run "
                              "was interrupted while saving (an older rpgkit); resume from a consistent copy")
        cks[skill] = ck
    remove_stale_temps(run_dir)
    truncate_metrics(run_dir / "metrics.csv", it)
    return st, cks


def remove_stale_temps(run_dir: Path) -> list[Path]:
    """Delete temp files a killed save left (``.<name>.*.tmp`` beside the checkpoints)."""
    stale = [p for p in run_dir.rglob(".*.tmp") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def truncate_metrics(path: Path, iteration: int) -> None:
    """Drop ``metrics.csv`` rows after ``iteration``, so a resumed run does not repeat iterations."""
    if not path.is_file():
        return
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
        header = list(rows[0].keys()) if rows else None
    keep = [r for r in rows if _iteration(r) is not None and _iteration(r) <= iteration]
    if header is None or len(keep) == len(rows):
        return
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=header)
        wr.writeheader()
        wr.writerows(keep)


def _iteration(row: dict) -> int | None:
    try:
        return int(float(row.get("iteration", "")))
    except ValueError:
        return None




@contextlib.contextmanager
def saved_on_interrupt(runner, run_dir: Path):
    """On Ctrl-C or SIGTERM, save ``runner`` (its last finished iteration) and raise one :class:`Interrupted`
    line. SIGTERM is what ``kill``, a batch scheduler or a shutdown sends, and a job started in the
    background of a non-interactive shell ignores SIGINT, so Ctrl-C alone would leave such runs to lose
    everything since their last periodic save."""
    previous = None
    if threading.current_thread() is threading.main_thread():
        def _term(signum, frame):
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGTERM, _term)
    try:
        yield
    except KeyboardInterrupt:
        runner.save()
        raise Interrupted(f"interrupted, saved iteration {runner.iteration} in {run_dir} "
                          "(continue with --resume)") from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
