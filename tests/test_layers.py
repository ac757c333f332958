"""The package layers (docs/layout.md): an import walk over rpgkit/ (AST, imports anywhere in a module)."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "rpgkit"

# Layer of each top-level module; a module may import its own layer's peers only where listed below,
# and any lower layer. ``errors``/``atomic`` are leaf utilities every layer may use.
LAYER = {
    "errors": 0, "atomic": 0, "assets": 0,
    "robot": 1, "human": 1,
    "motionlib": 2, "video": 2,
    "sim": 3, "retarget": 3,
    "tracking": 4,
    "policy": 5,
    "train": 6, "eval": 6, "deploy": 6,
    "samples": 7, "demo": 8,
    "commands": 9, "cli": 10, "__main__": 11,
}
# Same-layer imports that are part of the design (video grounding reads human clips, retarget writes motions).
ALLOWED_PEERS = {("human", "robot"), ("video", "motionlib"), ("retarget", "sim")}
APPS = {"train", "eval", "deploy"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in out if m == "rpgkit" or m.startswith("rpgkit.")}


def _top(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _violations() -> list[str]:
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        here = rel.parts[0].removesuffix(".py")
        if here == "__init__":
            continue
        assert here in LAYER, f"{rel}: new top-level module {here!r}; give it a layer in tests/test_layers.py"
        for mod in _imports(path):
            there = _top(mod)
            if there is None or there == here or there not in LAYER:
                continue
            where = f"rpgkit/{rel} imports {mod}"
            if here in APPS and there in APPS:
                bad.append(f"{where}: train, eval and deploy never import each other")
            elif there in ("cli", "commands") and LAYER[here] < LAYER["commands"]:
                bad.append(f"{where}: library code never imports the CLI")
            elif LAYER[there] > LAYER[here] or (LAYER[there] == LAYER[here] and (here, there) not in ALLOWED_PEERS):
                bad.append(f"{where}: layer {LAYER[here]} ({here}) must not import layer {LAYER[there]} ({there})")
    return bad


def test_no_module_imports_a_higher_layer_or_a_sibling_app():
    assert _violations() == []


def test_the_walk_sees_imports_inside_functions(tmp_path):
    src = "def f():\n    from rpgkit.deploy import pipeline\n    import rpgkit.eval.metrics\n"
    (tmp_path / "m.py").write_text(src)
    assert _imports(tmp_path / "m.py") == {"rpgkit.deploy", "rpgkit.deploy.pipeline", "rpgkit.eval.metrics"}
