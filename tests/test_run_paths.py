"""Paths stored in run folders resolve from any working directory."""

from __future__ import annotations

from pathlib import Path

from rpgkit.run_paths import resolve_stored, restored_path, stored_path

REPO = Path(__file__).resolve().parents[1]


def test_relative_paths_are_stored_relative_to_the_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "m.yaml").write_text("motions: []\n")
    run = tmp_path / "runs" / "a"
    s = stored_path("data/m.yaml", run)
    assert s == "../../data/m.yaml"
    monkeypatch.chdir(REPO)  # another working directory
    assert Path(resolve_stored(s, run)) == (tmp_path / "data" / "m.yaml").resolve()


def test_data_prefix_and_older_cwd_relative_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("RPGKIT_DATA", str(tmp_path))
    (tmp_path / "clip.npz").write_bytes(b"")
    s = stored_path(tmp_path / "clip.npz", "/elsewhere")
    assert s == "${RPGKIT_DATA}/clip.npz" and resolve_stored(s, "/elsewhere") == str(tmp_path / "clip.npz")
    # committed runs stored the manifest relative to the repository root: found from any folder
    monkeypatch.chdir(tmp_path)
    got = resolve_stored("datasets/manifests/rpg_fight.yaml", REPO / "runs" / "rpg_fight_stand")
    assert Path(got) == REPO / "datasets/manifests/rpg_fight.yaml" and Path(got).is_file()


def test_a_stored_path_moves_to_another_run_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "clip.npz").write_bytes(b"")
    assert restored_path("../../clip.npz", tmp_path / "runs" / "a", tmp_path / "x" / "y" / "b") == "../../../clip.npz"
    assert restored_path("/abs/clip.npz", "runs/a", "b") == "/abs/clip.npz"
    monkeypatch.delenv("RPGKIT_DATA", raising=False)
    assert restored_path("${RPGKIT_DATA}/clip.npz", "runs/a", "b") == "${RPGKIT_DATA}/clip.npz"
