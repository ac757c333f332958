"""The paper's three experiments over a set of methods: tracking (Table I), transition success (Table II)
and transition smoothness (Table III), plus the skill list (``--motions``) and method specs (``--method``).

A *method* is a name and either one policy per skill (hard switching between separately trained
experts: the paper's baseline) or a single policy that serves every skill (an RPG gating bundle).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rpgkit.atomic import write_text_atomic
from rpgkit.errors import RpgkitError
from rpgkit.eval import metrics
from rpgkit.eval import tables as tables_mod
from rpgkit.eval.perturb import PerturbConfig
from rpgkit.eval.plots import plot_gating, plot_gating_grid, plot_tracking
from rpgkit.eval.sim2sim import Sim2SimConfig
from rpgkit.eval.trials import Trial, TrialPool, TrialRunner, default_workers, plan_trials
from rpgkit.eval.video import RolloutVideo
from rpgkit.motionlib.feet import apply_feet_mode
from rpgkit.motionlib.ground import grounded
from rpgkit.motionlib.manifest import MANIFEST_SUFFIXES, MOTION_SUFFIXES, read_manifest
from rpgkit.policy.interface import Policy, PolicyInput, PolicyOutput, SwitchingPolicy
from rpgkit.policy.loader import load_policy
from rpgkit.robot import g1
from rpgkit.tracking.reference import ReferenceClip, load_reference


@dataclass(frozen=True)
class Skill:
    """A skill of the evaluation: its name (table label), reference clip file and the manifest's ``feet``
    option (``raw`` or ``clean``: the clip's sliding feet removed at load, as ``rpgkit train`` does)."""

    name: str
    path: Path
    feet: str = "raw"


def skill_name_from_path(path: Path) -> str:
    """A short label from a file name: ``..._video_kick_level1_filter_amass.pkl`` -> ``kick_level1``."""
    stem = path.stem
    if "video_" in stem:
        stem = stem.split("video_", 1)[1]
    return stem.removesuffix("_filter_amass")


def load_skills(spec: str | Path) -> list[Skill]:
    """Skills from a motion file, a folder of motion files (sorted), or a manifest.

    A manifest (YAML or JSON) is read as ``rpgkit train`` reads it (:mod:`rpgkit.motionlib.manifest`:
    ``{motions: [{file, skill, feet}]}`` or ``{skills: [{name, motion, feet}]}``); the order is the
    manifest order.
    """
    path = Path(spec)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix in MOTION_SUFFIXES)
        if not files:
            raise RpgkitError(f"{path}: no motion files ({', '.join(MOTION_SUFFIXES)}) in this folder")
        return [Skill(skill_name_from_path(p), p) for p in files]
    if not path.is_file():
        raise RpgkitError(f"{path}: not found; --motions takes a motion file, a folder or a manifest")
    if path.suffix in MOTION_SUFFIXES:
        return [Skill(skill_name_from_path(path), path)]
    if path.suffix not in MANIFEST_SUFFIXES:
        raise RpgkitError(f"{path}: unsupported --motions file; expected {MOTION_SUFFIXES + MANIFEST_SUFFIXES}")
    skills = [Skill(e.skill or e.name or skill_name_from_path(e.file), e.file, e.feet) for e in read_manifest(path)]
    names = [s.name for s in skills]
    if len(set(names)) != len(names):
        raise RpgkitError(f"{path}: skill names must be unique, got {names}")
    return skills


@dataclass
class Method:
    """A named controller: ``policy`` serves every skill (a switching baseline or a gating bundle)."""

    name: str
    policy: Policy
    specs: tuple[str, ...]


def parse_method(text: str, skills: int | list[str], motions: list | None = None,
                 policy_loader: Callable[..., Policy] | None = None) -> Method:
    """``NAME=POLICY[,POLICY...]``: one policy per skill (hard switching) or one for all skills.

    ``skills`` are the evaluation's skill names (or just their number) and ``motions`` their clips
    (``RobotMotion`` with ``skill`` = the name), handed to policies that need reference clips: the
    i-th of several policies gets clip i, a single policy gets all. A single policy that names its own
    skills (a gated bundle: ``policy.skills``) is mapped onto the evaluation's skills by name.
    """
    names = [f"skill{i}" for i in range(skills)] if isinstance(skills, int) else list(skills)
    if "=" not in text:
        raise RpgkitError(f"--method {text!r}: expected NAME=POLICY[,POLICY...]")
    name, rest = text.split("=", 1)
    specs = tuple(s.strip() for s in rest.split(",") if s.strip())
    if not name or not specs:
        raise RpgkitError(f"--method {text!r}: expected NAME=POLICY[,POLICY...]")
    if len(specs) not in (1, len(names)):
        raise RpgkitError(
            f"--method {name}: {len(specs)} policies for {len(names)} skills; give one per skill (in "
            "--motions order) or a single policy for all skills"
        )
    loader = policy_loader or (lambda spec, ms: load_policy(spec, motions=ms))
    if motions is None:
        policies = [loader(s, None) for s in specs]
    elif len(specs) == 1:
        policies = [loader(specs[0], list(motions))]
    else:
        policies = [loader(s, [motions[i]]) for i, s in enumerate(specs)]
    if len(policies) > 1:
        return Method(name, SwitchingPolicy(policies, name=name), specs)
    policy = policies[0]
    own = tuple(getattr(policy, "skills", ()) or ())
    if len(own) > 1 and not isinstance(skills, int):
        policy = SkillByName(policy, names)
    return Method(name, policy, specs)


class SkillByName:
    """A multi-skill policy (gated bundle) driven by the evaluation's skill indices, matched by name."""

    def __init__(self, policy: Policy, eval_skills: list[str]) -> None:
        own = list(policy.skills)
        missing = [s for s in eval_skills if s not in own]
        if missing:
            raise RpgkitError(f"policy {policy.name!r} has no skills {missing}; its skills: {own} "
                              "(name the --motions skills accordingly)")
        self.policy, self.name = policy, policy.name
        self._index = [own.index(s) for s in eval_skills]

    @property
    def control(self):
        return self.policy.control

    def reset(self) -> None:
        self.policy.reset()

    def act(self, inp: PolicyInput) -> PolicyOutput:
        return self.policy.act(dataclasses.replace(inp, skill=self._index[inp.skill]))


@dataclass
class Evaluation:
    """Results of one ``rpgkit eval`` run; ``to_json()`` is the documented layout."""

    skills: list[str]
    config: Sim2SimConfig
    n: int
    seed: int
    tracking: dict
    success: dict
    smoothness: dict
    rollouts: dict  # (method, kind, a, b, trial) -> Rollout, kept for plots and videos
    switch_window: tuple[float, float] = (0.2, 0.8)
    rule: metrics.SuccessRule = metrics.SuccessRule()
    transitions: dict = dataclasses.field(default_factory=dict)  # method -> a -> b -> outcome rates, trials
    success_perturbed: dict = dataclasses.field(default_factory=dict)  # the same under --perturb
    transitions_perturbed: dict = dataclasses.field(default_factory=dict)
    tracking_perturbed: dict = dataclasses.field(default_factory=dict)  # method -> skill -> mean metrics
    perturb: PerturbConfig | None = None

    def to_json(self) -> dict:
        out: dict = {}
        if self.tracking:
            out["tracking"] = self.tracking
        if self.tracking_perturbed:
            out["tracking_perturbed"] = self.tracking_perturbed
        if self.success:
            out["success"] = self.success
            out["transitions"] = self.transitions
        if self.success_perturbed:
            out["success_perturbed"] = self.success_perturbed
            out["transitions_perturbed"] = self.transitions_perturbed
        if self.smoothness:
            out["smoothness"] = self.smoothness
        out.update(n=self.n, seed=self.seed, sim_dt=self.config.sim_dt, skills=self.skills,
                   switch_window=list(self.switch_window), units=dict(metrics.UNITS),
                   success_rule=_rule_json(self.rule),
                   perturb=None if self.perturb is None else dataclasses.asdict(self.perturb),
                   config={k: v for k, v in dataclasses.asdict(self.config).items() if k not in ("sim_dt", "seed")})
        return out

    def save_json(self, path: str | Path) -> Path:
        return write_text_atomic(path, json.dumps(_finite(self.to_json()), indent=2) + "\n")


def _rule_json(rule: metrics.SuccessRule) -> dict:
    d = dataclasses.asdict(rule)
    d["points"] = list(d["points"])
    return d


def _finite(x):
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def load_skill_motions(skills: list[Skill], ground: bool = True) -> list:
    """The skills' clips, named after the skills, grounded on the floor when ``ground``."""

    out = []
    for s in skills:
        m = apply_feet_mode(dataclasses.replace(load_reference(s.path), skill=s.name), s.feet, s.path)
        out.append(grounded(m) if ground else m)
    return out


class ResultCache:
    """Finished pieces of an evaluation on disk (JSON), so an interrupted run resumes where it stopped.

    Entries are keyed by method name + policy specs + experiment; the file also stores a fingerprint
    of the settings (sim config, n, seed, skills), and a cache with another fingerprint is ignored.
    """

    def __init__(self, path: str | Path | None, fingerprint: dict) -> None:
        self.path = Path(path) if path is not None else None
        self.fingerprint = fingerprint
        self.entries: dict = {}
        if self.path is not None and self.path.is_file():
            try:
                doc = json.loads(self.path.read_text())
            except (OSError, json.JSONDecodeError):
                doc = {}
            if doc.get("fingerprint") == fingerprint:
                self.entries = doc.get("entries", {})

    def get(self, key: str):
        return self.entries.get(key)

    def put(self, key: str, value) -> None:
        self.entries[key] = value
        if self.path is not None:
            doc = {"fingerprint": self.fingerprint, "entries": self.entries}
            write_text_atomic(self.path, json.dumps(_finite(doc)) + "\n")


def _mean(values) -> float:
    vals = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(vals)) if vals else float("nan")


def evaluate(
    methods: list[Method],
    skills: list[Skill],
    tables: tuple[str, ...] = ("tracking",),
    config: Sim2SimConfig = Sim2SimConfig(),
    n: int = 20,
    seed: int = 0,
    switch_window: tuple[float, float] = (0.2, 0.8),
    progress: Callable[[str], None] | None = None,
    keep_rollouts: bool = True,
    recorder_factory: Callable[[str], Callable] | None = None,
    cache_path: str | Path | None = None,
    rule: metrics.SuccessRule = metrics.SuccessRule(),
    perturb: PerturbConfig | None = None,
    workers: int = 1,
) -> Evaluation:
    """Run the experiments behind ``tables`` (``tracking``, ``success``, ``smoothness``) for every method.

    Tracking runs each skill's clip alone (one rollout). Success and smoothness share the transition
    rollouts: for every pair (a, b), ``n`` trials start a and switch to b at seeded random times in
    ``switch_window`` (fractions of a's clip), then run b to its end. ``rule`` decides success (no
    fall, and the reference kept: :class:`~rpgkit.eval.metrics.SuccessRule`). With ``perturb``,
    Tables I and II also get their success under the ``--perturb`` preset (``n`` perturbed tracking
    rollouts per skill, and each transition trial again, perturbed). Every rollout has its own seed,
    so results do not depend on order or on ``workers`` (> 1: that many worker processes). With
    ``cache_path`` finished rollouts are stored as they complete and reused by a rerun with the same
    settings. ``recorder_factory(label)`` gives a per-rollout recorder (video) for the nominal
    tracking rollouts, or, without tracking, for the first trial of each transition pair; those run
    in this process.
    """
    motions = load_skill_motions(skills, config.ground_reference)
    clips = [ReferenceClip(m, name=s.name) for m, s in zip(motions, skills, strict=True)]
    names = [s.name for s in skills]
    fingerprint = {"config": dataclasses.asdict(config), "n": n, "seed": seed, "switch_window": list(switch_window),
                   "skills": [[s.name, str(s.path)] for s in skills], "rule": _rule_json(rule),
                   "perturb": None if perturb is None else dataclasses.asdict(perturb)}
    cache = ResultCache(cache_path, fingerprint)
    say = progress or (lambda _msg: None)
    trials = plan_trials(len(methods), [c.duration for c in clips], tables, n, seed, switch_window, perturb is not None)
    results: dict[Trial, dict] = {}
    rollouts: dict = {}
    todo: list[Trial] = []
    for tr in trials:
        hit = cache.get(_key(methods, tr, names))
        if hit is None:
            todo.append(tr)
        else:
            results[tr] = hit

    def keep(tr: Trial) -> bool:
        return keep_rollouts and tr.index == 0 and not tr.perturbed

    def finish(tr: Trial, hit: dict, r) -> None:
        cache.put(_key(methods, tr, names), hit)
        results[tr] = hit
        if r is not None and keep(tr):
            rollouts[(methods[tr.method].name, tr.kind, names[tr.a], names[tr.b], 0)] = r
        say(f"{len(results)}/{len(trials)} rollouts ({_label(methods, tr, names)})")

    # Video: the nominal tracking rollouts, or the first trial of each pair when there are none.
    def wants_video(tr: Trial) -> bool:
        return recorder_factory is not None and not tr.perturbed and (
            tr.kind == "tracking" or (tr.index == 0 and "tracking" not in tables))

    here = [tr for tr in todo if wants_video(tr) or workers <= 1]
    pooled = [tr for tr in todo if not (wants_video(tr) or workers <= 1)]
    if pooled:
        with TrialPool(min(workers, len(pooled)), methods, skills, config, rule, perturb) as pool:
            for tr, hit, r in pool.run((tr, keep(tr)) for tr in pooled):
                finish(tr, hit, r)
    if here:
        local = TrialRunner(clips, config, rule, perturb)
        for tr in here:
            rec = recorder_factory(_label(methods, tr, names)) if wants_video(tr) else None
            finish(tr, *local.run(methods[tr.method].policy, tr, rec))
    results = {tr: results[tr] for tr in trials}  # the planned order, whatever the completion order
    ev = _collect(methods, names, tables, n, seed, config, switch_window, rule, results, rollouts)
    ev.perturb = perturb
    return ev


def _key(methods: list[Method], tr: Trial, names: list[str]) -> str:
    m = methods[tr.method]
    return tr.key(f"{m.name}={','.join(m.specs)}", names)


def _label(methods: list[Method], tr: Trial, names: list[str]) -> str:
    label = f"{methods[tr.method].name} {names[tr.a]}" + ("" if tr.kind == "tracking" else f" -> {names[tr.b]}")
    return label + (" perturbed" if tr.perturbed else "")


def _rates(hits: list[dict]) -> dict:
    return {**{k: _mean(h[k] for h in hits) for k in ("success", "survived", "lost_tracking")}, "n": len(hits)}


def _collect(methods, names, tables, n, seed, config, switch_window, rule, results, rollouts) -> Evaluation:
    """Per-method tables from the per-trial results."""
    tracking: dict = {}
    tracking_perturbed: dict = {}
    groups: dict = {}  # (method, a, b, perturbed) -> transition hits
    for tr, hit in results.items():
        m, a, b = methods[tr.method].name, names[tr.a], names[tr.b]
        if tr.kind == "tracking" and not tr.perturbed:
            tracking.setdefault(m, {})[a] = dict(hit)
        elif tr.kind == "tracking":
            tracking_perturbed.setdefault(m, {}).setdefault(a, []).append(hit)
        else:
            groups.setdefault((m, a, b, tr.perturbed), []).append((tr, hit))
    perturbed_means: dict = {}
    for m, per in tracking_perturbed.items():
        for a, hits in per.items():
            mean = {k: _mean(h[k] for h in hits) for k in hits[0] if k != "fail_time"}
            perturbed_means.setdefault(m, {})[a] = {**mean, "n": len(hits)}
            tracking[m][a]["success_perturbed"] = mean["success"]
    out: dict = {"success": {}, "success_perturbed": {}, "smoothness": {}, "transitions": {},
                 "transitions_perturbed": {}}
    for (m, a, b, perturbed), pairs in groups.items():
        tag = "_perturbed" if perturbed else ""
        hits = [h for _, h in pairs]
        # Each trial's switch and fall times [s, from the rollout's start]: where in a and b the failures lie.
        rates = {**_rates(hits), "trials": [
            {"switch_time": tr.switch_time, "success": h["success"], "survived": h["survived"],
             "fail_time": h.get("fail_time")} for tr, h in sorted(pairs, key=lambda p: p[0].index)]}
        out["success" + tag].setdefault(m, {}).setdefault(a, {})[b] = rates["success"]
        out["transitions" + tag].setdefault(m, {}).setdefault(a, {})[b] = rates
        if not perturbed:
            out["smoothness"].setdefault(m, {}).setdefault(a, {})[b] = _mean(h["maccj"] for h in hits)
    has_success = "success" in tables
    return Evaluation(names, config, n, seed, tracking, out["success"] if has_success else {},
                      out["smoothness"] if "smoothness" in tables else {}, rollouts, tuple(switch_window), rule,
                      out["transitions"] if has_success else {}, out["success_perturbed"] if has_success else {},
                      out["transitions_perturbed"] if has_success else {}, perturbed_means)


@dataclass
class EvalRun:
    """What ``rpgkit eval`` shows and writes: the evaluation, its rich tables and the files written."""

    evaluation: Evaluation
    tables: list
    written: list[Path]


def run_eval(
    methods: list[str],
    motions: str | Path,
    table: str = "tracking",
    n: int = 20,
    seed: int = 0,
    sim_dt: float | None = None,
    obs_noise: float | None = None,
    control_delay: float | None = None,
    friction: float | None = None,
    init: str | None = None,
    json_out: str | Path | None = None,
    md_out: str | Path | None = None,
    video: str | Path | None = None,
    plots: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    resume: bool = False,
    switch_window: tuple[float, float] = (0.2, 0.8),
    sim_config: str | Path | None = None,
    track_limit: float | None = None,
    track_window: float | None = None,
    track_settle: float | None = None,
    perturb: bool = False,
    workers: int | None = None,
) -> EvalRun:
    """The whole ``rpgkit eval`` command: parse specs, run the experiments, render and write outputs.

    Sim settings: ``sim_config`` (YAML of :class:`Sim2SimConfig` fields), then the arguments that are
    not None. ``track_*`` override the :class:`~rpgkit.eval.metrics.SuccessRule` fields ``limit``,
    ``window`` and ``settle``. ``perturb`` adds the ``--perturb`` preset's success (Tables I and II);
    ``workers`` processes run the trials (None: one per CPU). With ``json_out``, finished rollouts
    are cached in ``<json_out>.partial.json`` while the run goes; ``resume=True`` reuses that cache
    (same settings only); the cache is removed when the run ends.
    """
    valid = (*tables_mod.TABLE_NAMES, "all")
    if table not in valid:
        raise RpgkitError(f"unknown table {table!r}; valid tables: {list(valid)}")
    if n < 1:
        raise RpgkitError(f"--n must be >= 1, got {n}")
    if workers is not None and workers < 1:
        raise RpgkitError(f"--workers must be >= 1, got {workers}")
    lo, hi = switch_window
    if not 0.0 <= lo < hi <= 1.0:
        raise RpgkitError(f"--switch-window must be two fractions 0 <= lo < hi <= 1 of skill a's clip, "
                          f"got {lo}, {hi}")
    names = tables_mod.TABLE_NAMES if table == "all" else (table,)
    given = {"sim_dt": sim_dt, "obs_noise": obs_noise, "control_delay": control_delay, "friction": friction,
             "init": init, "seed": seed}
    if sim_config is not None:
        config = Sim2SimConfig.from_yaml(sim_config, **given)
    else:
        config = Sim2SimConfig(**{k: v for k, v in given.items() if v is not None})
    rule_given = {"limit": track_limit, "window": track_window, "settle": track_settle}
    rule = metrics.SuccessRule(**{k: v for k, v in rule_given.items() if v is not None})
    skills = load_skills(motions)
    motions = load_skill_motions(skills, config.ground_reference)
    parsed = [parse_method(m, [s.name for s in skills], motions) for m in methods]
    if len({m.name for m in parsed}) != len(parsed):
        raise RpgkitError(f"--method names must be unique, got {[m.name for m in parsed]}")
    recorder = None
    if video is not None:
        recorder = RolloutVideo(video)
    cache_path = Path(json_out).with_suffix(".partial.json") if json_out is not None else None
    if cache_path is not None and not resume:
        cache_path.unlink(missing_ok=True)
    ev = evaluate(parsed, skills, names, config, n=n, seed=seed, progress=progress, switch_window=(lo, hi),
                  recorder_factory=recorder.recorder if recorder is not None else None,
                  cache_path=cache_path, rule=rule, perturb=PerturbConfig() if perturb else None,
                  workers=default_workers() if workers is None else workers)
    result = ev.to_json()
    written: list[Path] = []
    if json_out is not None:
        written.append(ev.save_json(json_out))
        cache_path.unlink(missing_ok=True)
    if md_out is not None:
        written.append(write_text_atomic(md_out, tables_mod.markdown_report(result, names)))
    if recorder is not None and (p := recorder.write()) is not None:
        written.append(p)
    if plots is not None:
        written += write_plots(ev, plots)
    else:
        # A gate was evaluated: one summary figure of its weights per gate (next to the JSON/Markdown);
        # --plots writes a figure per rollout instead.
        written += write_gating_summaries(ev, Path(json_out or md_out or "eval"))
    return EvalRun(ev, [tables_mod.rich_table(result, t) for t in tables_mod.available_tables(result, names)],
                   written)


def write_gating_summaries(ev: Evaluation, anchor: Path) -> list[Path]:
    """``<anchor stem>_gating_<method>.png`` for each method whose rollouts report gate weights: the first
    trial of every transition pair in one grid (:func:`~rpgkit.eval.plots.plot_gating_grid`), or, for an
    evaluation without transitions (Table I only), each skill's tracking rollout on the grid's diagonal."""
    per_method: dict[str, tuple[dict, dict]] = {}  # method -> (transition rollouts, tracking rollouts) by (a, b)
    for (method, kind, a, b, _i), r in ev.rollouts.items():
        if "gate_weights" in r.arrays:
            switches, clips = per_method.setdefault(method, ({}, {}))
            (clips if kind == "tracking" else switches)[(a, b)] = r
    out = []
    for method, (switches, clips) in per_method.items():
        rollouts, what = (switches, "at the switch") if switches else (clips, "on each clip")
        out.append(plot_gating_grid(rollouts, anchor.with_name(f"{anchor.stem}_gating_{_file_stem(method)}.png"),
                                    tuple(ev.skills), title=f"{method}: gate weights {what} (expert of a "
                                    "blue, of b red; upper body solid, lower dashed)"))
    return out


def _file_stem(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def write_plots(ev: Evaluation, folder: str | Path, tracking: bool = True) -> list[Path]:
    """Joint-tracking plots (each tracking rollout and the first trial of each transition, with the
    switch marked; skipped with ``tracking=False``) and a gating-weight plot for every rollout that
    has gate weights."""
    folder = Path(folder)
    out = []
    for (method, kind, a, b, _i), r in ev.rollouts.items():
        stem = f"{method}_{a}" if kind == "tracking" else f"{method}_{a}_to_{b}"
        stem = _file_stem(stem)
        label = f"{method}: {a}"
        if kind != "tracking":
            label += f" -> {b} at {r.schedule.switch_times[0]:.2f} s"
        if tracking:
            out.append(plot_tracking(r, folder / f"{kind}_{stem}.png", g1.joint_names(ev.config.variant),
                                     title=label + (" (fell)" if r.fell else "")))
        if "gate_weights" in r.arrays:
            out.append(plot_gating(r, folder / f"gating_{stem}.png", tuple(ev.skills),
                                   title=f"{method}: {a} -> {b}"))
    return out
