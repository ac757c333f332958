"""The rollouts of an evaluation as independent, seeded trials, run one after another or in worker processes.

Every trial carries its own seed (observation noise, and with ``--perturb`` its disturbances), so a
trial gives the same result wherever and in whatever order it runs: a parallel evaluation prints the
same tables as a serial one. Workers are spawned processes; each builds its own runner and loads the
methods again (from their specs when a policy cannot be pickled, e.g. an ONNX session).
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from rpgkit.eval import metrics
from rpgkit.eval.perturb import PerturbConfig
from rpgkit.eval.sim2sim import Schedule, Sim2SimConfig, Sim2SimRunner


def trial_seed(seed: int, *parts: int) -> int:
    return int(np.random.SeedSequence([seed, *parts]).generate_state(1)[0])


_PERTURB_STREAM = 7919  # keeps perturbation seeds apart from the noise seeds; no method index: all
# methods meet the same disturbances in the same trial


@dataclass(frozen=True)
class Trial:
    """One rollout: a tracking run of skill ``a`` (``b == a``, no switch), or a transition a -> b switching
    at ``switch_time`` [s]. ``seed`` seeds the observation noise; ``perturb_seed`` (when not None) the
    ``--perturb`` draw."""

    method: int
    kind: str  # "tracking" | "transition"
    a: int
    b: int
    index: int
    seed: int
    switch_time: float | None = None
    perturb_seed: int | None = None

    @property
    def perturbed(self) -> bool:
        return self.perturb_seed is not None

    @property
    def schedule(self) -> Schedule:
        return Schedule((self.a,)) if self.switch_time is None else Schedule((self.a, self.b), (self.switch_time,))

    def key(self, tag: str, names: list[str]) -> str:
        """Cache key (method name + specs, experiment, skills, trial, switch time, perturbed)."""
        suffix = "|perturbed" if self.perturbed else ""
        if self.kind == "tracking":
            return f"{tag}|tracking|{names[self.a]}" + (f"|{self.index}" if self.perturbed else "") + suffix
        return f"{tag}|transition|{names[self.a]}|{names[self.b]}|{self.index}|{self.switch_time:.3f}{suffix}"


def switch_times(rng: np.random.Generator, duration_a: float, n: int, window: tuple[float, float]) -> np.ndarray:
    """``n`` seeded switch times [s], uniform in ``window`` (fractions) of skill a's clip, on the 50 Hz grid."""
    lo, hi = window
    t = rng.uniform(lo * duration_a, hi * duration_a, size=n)
    return np.maximum(np.round(t / 0.02) * 0.02, 0.02)


def plan_trials(num_methods: int, durations: list[float], tables: tuple[str, ...], n: int, seed: int,
                switch_window: tuple[float, float], perturb: bool = False) -> list[Trial]:
    """Every rollout the requested tables need, in a fixed order.

    Tracking: one nominal rollout per skill (and ``n`` perturbed ones with ``perturb``). Transitions:
    ``n`` trials per pair (a, b) at seeded switch times, the same for every method (and the same
    times again, perturbed, with ``perturb``).
    """
    trials: list[Trial] = []
    K = len(durations)
    for mi in range(num_methods):
        if "tracking" in tables:
            trials += [Trial(mi, "tracking", k, k, 0, trial_seed(seed, mi, k)) for k in range(K)]
            if perturb:
                trials += [Trial(mi, "tracking", k, k, i, trial_seed(seed, mi, k, i, 1),
                                 perturb_seed=trial_seed(seed, _PERTURB_STREAM, k, i))
                           for k in range(K) for i in range(n)]
        if "success" in tables or "smoothness" in tables:
            rng = np.random.default_rng(seed)
            for a in range(K):
                for b in range(K):
                    times = switch_times(rng, durations[a], n, switch_window)
                    trials += [Trial(mi, "transition", a, b, i, trial_seed(seed, mi, a, b, i), float(ts))
                               for i, ts in enumerate(times)]
                    if perturb and "success" in tables:
                        trials += [Trial(mi, "transition", a, b, i, trial_seed(seed, mi, a, b, i), float(ts),
                                         trial_seed(seed, _PERTURB_STREAM, a, b, i)) for i, ts in enumerate(times)]
    return trials


class TrialRunner:
    """Runs trials in one process: a runner for nominal trials, one per perturbation for perturbed ones."""

    def __init__(self, clips, config: Sim2SimConfig, rule: metrics.SuccessRule,
                 perturb: PerturbConfig | None = None) -> None:
        self.clips, self.config, self.rule, self.perturb = clips, config, rule, perturb
        self.runner = Sim2SimRunner(clips, config)

    def duration(self, trial: Trial) -> float:
        return (trial.switch_time or 0.0) + self.clips[trial.b].duration

    def run(self, policy, trial: Trial, recorder=None):
        """Simulate one trial; returns (its metrics as a JSON-able dict, the rollout)."""
        if trial.perturbed:
            if self.perturb is None:
                raise ValueError("a perturbed trial needs a PerturbConfig")
            p = self.perturb.sample(trial.perturb_seed, self.duration(trial))
            runner = Sim2SimRunner(self.clips, p.sim_config(self.config), robot=self.runner.robot)
            r = runner.run(policy, trial.schedule, recorder=recorder, seed=trial.seed, perturbation=p)
        else:
            r = self.runner.run(policy, trial.schedule, recorder=recorder, seed=trial.seed)
        if trial.kind == "tracking":
            return metrics.tracking_metrics(r, self.rule), r
        return {**metrics.outcome(r, self.rule), "maccj": metrics.transition_smoothness(r)}, r


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


# -- worker processes ---------------------------------------------------------------------------------
_WORKER: dict = {}


def _method_payload(method) -> tuple[str, object]:
    """A method as workers can rebuild it: pickled when possible, else its ``NAME=SPEC,...`` text."""
    try:
        return "pickle", pickle.dumps(method)
    except (TypeError, pickle.PicklingError, AttributeError):
        return "spec", f"{method.name}={','.join(method.specs)}"


def _init_worker(payloads, skills, config, rule, perturb) -> None:
    # An exception here would make the pool start new workers forever: keep it for the first job.
    try:
        _build_worker(payloads, skills, config, rule, perturb)
    except Exception as exc:  # noqa: BLE001 - re-raised in the parent by the first job
        _WORKER["error"] = exc


def _build_worker(payloads, skills, config, rule, perturb) -> None:
    import torch

    from rpgkit.eval.evaluate import load_skill_motions, parse_method
    from rpgkit.tracking.reference import ReferenceClip

    torch.set_num_threads(1)
    motions = load_skill_motions(skills, config.ground_reference)
    names = [s.name for s in skills]
    clips = [ReferenceClip(m, name=s.name) for m, s in zip(motions, skills, strict=True)]
    methods = [pickle.loads(p) if kind == "pickle" else parse_method(p, names, motions) for kind, p in payloads]
    _WORKER.update(methods=methods, runner=TrialRunner(clips, config, rule, perturb))


def _run_in_worker(job: tuple[Trial, bool]):
    trial, keep = job
    if "error" in _WORKER:
        raise _WORKER["error"]
    hit, r = _WORKER["runner"].run(_WORKER["methods"][trial.method].policy, trial)
    return trial, hit, (r if keep else None)


class TrialPool:
    """``workers`` spawned processes that run trials; results come back as they finish."""

    def __init__(self, workers: int, methods, skills, config: Sim2SimConfig, rule: metrics.SuccessRule,
                 perturb: PerturbConfig | None) -> None:
        payloads = [_method_payload(m) for m in methods]
        # Spawned, not forked: a forked child of a process that has run torch or ONNX Runtime may hang,
        # and spawn hands the parent's sys.path to the child (a fork server does not).
        ctx = multiprocessing.get_context("spawn")
        self._pool = ctx.Pool(workers, initializer=_init_worker, initargs=(payloads, skills, config, rule, perturb))

    def run(self, jobs: Iterable[tuple[Trial, bool]]) -> Iterator[tuple[Trial, dict, object]]:
        """(trial, metrics, rollout or None) for each ``(trial, keep_rollout)`` job, in completion order."""
        yield from self._pool.imap_unordered(_run_in_worker, list(jobs), chunksize=1)

    def close(self) -> None:
        self._pool.close()
        self._pool.join()

    def __enter__(self) -> TrialPool:
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is not None:
            self._pool.terminate()
        self.close()
