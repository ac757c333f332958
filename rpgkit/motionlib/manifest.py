"""Motion manifests: which clip files make up a training or evaluation set, under which skill names.

One reader for every command that takes ``--motions x.yaml`` (``rpgkit train``, ``rpgkit eval``, the
motion library), so they accept and refuse the same files. Two spellings:

- the project's ``motions: [{file: path, skill: kick, name: ..., feet: raw|clean}, ...]`` (an entry may
  also be a plain path string);
- the evaluator's older ``skills: [{name: kick, motion: path, feet: ...}, ...]``.

Environment variables in paths expand (``${RPGKIT_DATA}/asap/g1/...``); relative paths are relative to
the manifest's folder. ``feet: clean`` asks for the clip's sliding feet to be removed at load
(:func:`rpgkit.motionlib.feet.clean_feet`); the reader only checks the value.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from rpgkit.errors import MotionFormatError

MANIFEST_SUFFIXES = (".yaml", ".yml", ".json")  # JSON is YAML
MOTION_SUFFIXES = (".npz", ".pkl", ".csv")  # clip files a folder or a manifest entry may name
FEET_MODES = ("raw", "clean")

# spelling -> (its file key, its name key, the keys an entry may carry)
_SPELLINGS = {
    "motions": ("file", "skill", ("file", "skill", "name", "feet")),
    "skills": ("motion", "name", ("motion", "name", "feet")),
}


@dataclass(frozen=True)
class ManifestEntry:
    """One clip of a manifest: its file (resolved, existing), the skill it is for (``None``: the file's
    own), an optional display ``name`` and the ``feet`` option."""

    file: Path
    skill: str | None
    name: str | None = None
    feet: str = "raw"


def read_manifest(path: str | os.PathLike, skip_missing: bool = False) -> list[ManifestEntry]:
    """The entries of a manifest, in file order; a bad file raises :class:`MotionFormatError` naming the
    file and the field (``motions[2].file``). ``skip_missing`` leaves out entries whose clip file is not
    on this machine instead (e.g. third-party data that was not installed)."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise MotionFormatError(path, None, "file not found")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise MotionFormatError(path, None, f"not valid YAML ({exc})") from None
    key = next((k for k in _SPELLINGS if isinstance(doc, dict) and k in doc), "motions")
    file_key, name_key, allowed = _SPELLINGS[key]
    items = doc.get(key) if isinstance(doc, dict) else None
    if not isinstance(items, list) or not items:
        raise MotionFormatError(path, key, "expected a non-empty list `motions: [{file: ..., skill: ...}]` "
                                           "(or `skills: [{name: ..., motion: ...}]`)")
    entries = []
    for i, item in enumerate(items):
        where = f"{key}[{i}]"
        item = {file_key: item} if isinstance(item, str) else item
        if not isinstance(item, dict) or file_key not in item:
            raise MotionFormatError(path, where, f"expected {{{file_key}: ..., {name_key}: ...}}")
        unknown = sorted(set(item) - set(allowed))
        if unknown:
            raise MotionFormatError(path, where, f"unknown keys {unknown}; valid: {list(allowed)}")
        feet = str(item.get("feet", "raw"))
        if feet not in FEET_MODES:
            raise MotionFormatError(path, f"{where}.feet", f"unknown value {feet!r}; valid: {list(FEET_MODES)}")
        raw = str(item[file_key])
        if "RPGKIT_DATA" in raw and "RPGKIT_DATA" not in os.environ:
            raise MotionFormatError(path, f"{where}.{file_key}",
                                    f"{raw!r} uses $RPGKIT_DATA, which is not set (point it at the real-data folder)")
        f = (path.parent / os.path.expandvars(raw)).resolve()
        if not f.is_file():
            if skip_missing:
                continue
            raise MotionFormatError(path, f"{where}.{file_key}", f"{f} not found")
        skill = item.get(name_key)
        name = item.get("name") if key == "motions" else None
        entries.append(ManifestEntry(f, str(skill) if skill else None, str(name) if name else None, feet))
    return entries


__all__ = ["FEET_MODES", "MANIFEST_SUFFIXES", "MOTION_SUFFIXES", "ManifestEntry", "read_manifest"]
