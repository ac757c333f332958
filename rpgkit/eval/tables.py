"""Tables I-III of the RPG paper from an evaluation result, as rich tables (terminal) and Markdown.

The input is the JSON layout of :meth:`rpgkit.eval.evaluate.Evaluation.to_json`:
``tracking {method: {skill: {E_mpjpe, ..., success}}}``, ``success {method: {a: {b: rate}}}``,
``smoothness {method: {a: {b: E_maccj}}}`` and, after ``--perturb``, ``success_perturbed`` in each
Table I cell and a ``success_perturbed`` matrix. As in the paper, the best method of each group is
bold (lowest error / E_maccj, highest success rate). Table I prints the paper's six columns, the
global and root-relative body-position errors and success; the JSON has every metric.
"""

from __future__ import annotations

import math

from rich.table import Table

from rpgkit.eval.metrics import BODY_KEYS, TRACKING_KEYS, UNITS

TABLE_NAMES = ("tracking", "success", "smoothness")
_TITLES = {
    "tracking": "Table I: Expert policies, tracking effectiveness",
    "success": "Table II: Success rate of transition E_succ,{n}^(a->b)",
    "success_perturbed": "Table II with --perturb: success rate of transition E_succ,{n}^(a->b)",
    "smoothness": "Table III: Smoothness while transition E_maccj [rad/s^2]",
}
_HIGHER_IS_BETTER = ("success", "success_perturbed")


def _fmt(v, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if abs(v) >= 100:
        return f"{v:.1f}"
    return f"{v:.2f}" if abs(v) >= 10 else f"{v:.{digits}f}"


def _best(values: dict[str, float | None], higher_is_better: bool) -> set[str]:
    vals = {k: v for k, v in values.items() if v is not None and math.isfinite(v)}
    if len(vals) < 2:
        return set()
    target = max(vals.values()) if higher_is_better else min(vals.values())
    return {k for k, v in vals.items() if v == target}


def _rows_tracking(result: dict) -> tuple[list[str], list[tuple[str, str, list[tuple[str, bool]]]]]:
    data = result["tracking"]
    methods = list(data)
    skills = list(dict.fromkeys(s for m in methods for s in data[m]))
    perturbed = any("success_perturbed" in data[m].get(s, {}) for m in methods for s in skills)
    cols = [*TRACKING_KEYS, *BODY_KEYS, "success", *(["success_perturbed"] if perturbed else [])]
    header = ["Motions", "Experiments", *[f"{k} [{UNITS.get(k, 'fraction')}]" for k in cols]]
    rows = []
    for s in skills:
        best = {k: _best({m: data[m].get(s, {}).get(k) for m in methods}, k in _HIGHER_IS_BETTER) for k in cols}
        for m in methods:
            vals = data[m].get(s, {})
            rows.append((s, m, [(_fmt(vals.get(k), 2 if k in _HIGHER_IS_BETTER else 4), m in best[k])
                                for k in cols]))
    return header, rows


def _rows_matrix(result: dict, key: str) -> tuple[list[str], list[tuple[str, str, list[tuple[str, bool]]]]]:
    data = result[key]
    methods = list(data)
    starts = list(dict.fromkeys(a for m in methods for a in data[m]))
    targets = list(dict.fromkeys(b for m in methods for a in data[m] for b in data[m][a]))
    higher = key in _HIGHER_IS_BETTER
    label = f"E_succ,{result.get('n', 'n')}" if higher else "E_maccj"
    header = ["Start (a)", label, *targets]
    rows = []
    for a in starts:
        best = {b: _best({m: data[m].get(a, {}).get(b) for m in methods}, higher) for b in targets}
        for m in methods:
            vals = data[m].get(a, {})
            rows.append((a, m, [(_fmt(vals.get(b), 2 if higher else 4), m in best[b]) for b in targets]))
    return header, rows


def _rows(result: dict, name: str):
    return _rows_tracking(result) if name == "tracking" else _rows_matrix(result, name)


def available_tables(result: dict, names: tuple[str, ...] = TABLE_NAMES) -> list[str]:
    """The tables of ``names`` that ``result`` has data for (Table II with --perturb follows Table II)."""
    out = []
    for n in names:
        out += [t for t in ((n, "success_perturbed") if n == "success" else (n,)) if result.get(t)]
    return out


def rich_table(result: dict, name: str) -> Table:
    """One of the paper's tables as a :class:`rich.table.Table` (groups separated by lines)."""
    header, rows = _rows(result, name)
    caption = None
    if name == "tracking":
        caption = "units: " + ", ".join(f"{k} {UNITS[k]}" for k in (*TRACKING_KEYS, *BODY_KEYS))
        rule = result.get("success_rule")
        if rule:
            caption += (f"; success: no fall and the torso/end-effector error's {rule['window']:g} s mean "
                        f"stays <= {rule['limit']:g} m")
        header = [h.split(" [")[0] for h in header]
    table = Table(title=_TITLES[name].format(n=result.get("n", "n")), caption=caption, show_lines=False)
    for i, h in enumerate(header):
        table.add_column(h, justify="left" if i < 2 else "right", no_wrap=True)
    prev = None
    for group, method, cells in rows:
        if prev is not None and group != prev:
            table.add_section()
        table.add_row(group if group != prev else "", method,
                      *[f"[bold]{v}[/]" if bold else v for v, bold in cells])
        prev = group
    return table


def markdown_table(result: dict, name: str) -> str:
    """One of the paper's tables in GitHub Markdown (best values in bold)."""
    header, rows = _rows(result, name)
    lines = [f"**{_TITLES[name].format(n=result.get('n', 'n'))}**", "",
             "| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|"]
    prev = None
    for group, method, cells in rows:
        cells_txt = [f"**{v}**" if bold else v for v, bold in cells]
        lines.append("| " + " | ".join([group if group != prev else "", method, *cells_txt]) + " |")
        prev = group
    return "\n".join(lines) + "\n"


def markdown_report(result: dict, names: tuple[str, ...] = TABLE_NAMES) -> str:
    """All requested tables, plus the run settings, as one Markdown document."""
    parts = [markdown_table(result, n) for n in available_tables(result, names)]
    cfg = result.get("config", {})
    parts.append(f"sim_dt {result.get('sim_dt')} s, n {result.get('n')}, seed {result.get('seed')}, "
                 + ", ".join(f"{k} {v}" for k, v in cfg.items()) + "\n")
    if rule := result.get("success_rule"):
        parts.append("success: no fall, and the trailing {window:g} s mean of the worst position error of "
                     "{pts} stays <= {limit:g} m (checked from {settle:g} s after a switch; units: {units})\n".format(
                         pts=", ".join(rule["points"]), units=", ".join(
                             f"{k} {UNITS[k]}" for k in (*TRACKING_KEYS, *BODY_KEYS)), **rule))
    return "\n".join(parts)
