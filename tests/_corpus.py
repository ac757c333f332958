"""A corpus of bad inputs for every rpgkit command, generated at test time from small files.

Each :class:`Case` is an argument list for ``rpgkit`` plus the files it reads; ``build_corpus(root)``
writes the files under ``root`` and returns the cases. ``tests/test_bad_inputs.py`` runs them all.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from _hostile import Payload, hostile_checkpoint, hostile_pickle

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "datasets/samples/punch_keyframed.npz"


@dataclass
class Case:
    name: str
    argv: list[str]
    names: str  # what the error line must contain (a file name or an option)
    kind: str  # the class: checkpoint, output, traceback, config, garbage, disk
    outputs: tuple[Path, ...] = ()  # must not exist afterwards
    env: dict = field(default_factory=dict)


def _robot_npz(path: Path, **changes) -> Path:
    z = dict(np.load(SAMPLE))
    for k, v in changes.items():
        if v is None:
            z.pop(k, None)
        else:
            z[k] = v
    with open(path, "wb") as f:  # np.savez would refuse nothing; allow_pickle writes object arrays too
        np.savez(f, **z)
    return path


def _amass(path: Path, T: int = 12, scale: float = 1.0, **changes) -> Path:
    rng = np.random.default_rng(0)
    z = {"poses": 0.1 * rng.standard_normal((T, 72)), "trans": scale * np.c_[np.linspace(0, 0.3, T), np.zeros(T),
         np.full(T, 0.9)], "betas": np.zeros(10), "gender": np.array("neutral"), "mocap_framerate": np.array(30.0)}
    z.update(changes)
    with open(path, "wb") as f:
        np.savez(f, **{k: v for k, v in z.items() if v is not None})
    return path


def _bvh(path: Path, value: str = "0.0") -> Path:
    path.write_text(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
        "Yrotation\n End Site\n {\n  OFFSET 0 10 0\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.033333\n"
        f"0 90 0 0 0 0\n0 90 {value} 0 0 0\n"
    )
    return path


def _video(path: Path, size=(16, 12), n=6) -> Path:
    import cv2

    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, size)
    for i in range(n):
        w.write(np.full((size[1], size[0], 3), 20 * i, np.uint8))
    w.release()
    return path


def build_corpus(root: Path, marker: Path) -> list[Case]:
    root.mkdir(parents=True, exist_ok=True)
    d = root / "in"
    d.mkdir(exist_ok=True)
    o = root / "out"
    cases: list[Case] = []

    def add(name, argv, names, kind, *outputs, env=None):
        cases.append(Case(name, [str(a) for a in argv], str(names), kind, tuple(outputs), env or {}))

    # --- robot motion files: every command that reads one ---------------------------------------------
    T = np.load(SAMPLE)["joint_pos"].shape[0]
    motions = {
        "object_array": _robot_npz(d / "object.npz", skill=np.array([{"a": 1}], dtype=object)),
        "fps_text": _robot_npz(d / "fps_text.npz", fps=np.array("fast")),
        "fps_empty": _robot_npz(d / "fps_empty.npz", fps=np.array([])),
        "fps_negative": _robot_npz(d / "fps_negative.npz", fps=np.array(-30.0)),
        "schema_text": _robot_npz(d / "schema_text.npz", schema_version=np.array("one")),
        "schema_empty": _robot_npz(d / "schema_empty.npz", schema_version=np.array([])),
        "nan_joints": _robot_npz(d / "nan.npz", joint_pos=np.full((T, 23), np.nan)),
        "inf_root": _robot_npz(d / "inf_root.npz", root_pos=np.full((T, 3), np.inf)),
        "complex_joints": _robot_npz(d / "complex.npz", joint_pos=np.load(SAMPLE)["joint_pos"] * (1 + 1j)),
        "zero_frames": _robot_npz(d / "zero.npz", joint_pos=np.zeros((0, 23)), root_pos=np.zeros((0, 3)),
                                  root_quat=np.zeros((0, 4)), body_pos_w=None, body_quat_w=None, contact=None),
        "missing_joint_pos": _robot_npz(d / "missing.npz", joint_pos=None),
    }
    (d / "truncated.npz").write_bytes(SAMPLE.read_bytes()[:300])
    motions["truncated"] = d / "truncated.npz"
    (d / "empty.npz").write_bytes(b"")
    motions["empty"] = d / "empty.npz"
    (d / "text.npz").write_text("fps: 30\n")
    motions["text"] = d / "text.npz"
    motions["hostile_pickle"] = hostile_pickle(d / "hostile.pkl", marker)
    (d / "garbage.csv").write_text("a,b,c\n1,2\n")
    motions["bad_csv"] = d / "garbage.csv"
    for key, f in motions.items():
        add(f"motion_info/{key}", ["motion", "info", f], f, "traceback")
        add(f"motion_convert/{key}", ["motion", "convert", f, o / f"{key}.npz"], f, "traceback", o / f"{key}.npz")
        add(f"motion_render/{key}", ["motion", "render", f, "-o", o / f"{key}.png"], f, "traceback", o / f"{key}.png")
        add(f"motion_lib/{key}", ["motion", "lib", f], f, "traceback")
        add(f"eval/{key}", ["eval", "--method", "z=zero", "--motions", f, "--n", "1"], f, "traceback")
        add(f"train_experts/{key}", ["train", "experts", "--motions", f, "--out", o / f"run_{key}", "--iterations", 1,
                                     "--num-envs", 2], f, "traceback", o / f"run_{key}")

    # --- human motion files: retarget ----------------------------------------------------------------
    T = 12
    humans = {
        "object_array": _amass(d / "h_object.npz", betas=np.array([None], dtype=object)),
        "nan_trans": _amass(d / "h_nan.npz", trans=np.full((T, 3), np.nan)),
        "inf_trans": _amass(d / "h_inf.npz", trans=np.full((T, 3), np.inf)),
        "zero_frames": _amass(d / "h_zero.npz", poses=np.zeros((0, 72)), trans=np.zeros((0, 3))),
        "fps_text": _amass(d / "h_fps.npz", mocap_framerate=np.array("thirty")),
        "complex_poses": _amass(d / "h_complex.npz", poses=np.zeros((T, 72)) * 1j),
        "trans_in_cm": _amass(d / "h_cm.npz", T=30, scale=100.0),
        "bvh_text_value": _bvh(d / "h_text.bvh", "abc"),
        "bvh_truncated": _bvh(d / "h_trunc.bvh").with_suffix(".bvh"),
    }
    humans["bvh_truncated"].write_text(humans["bvh_truncated"].read_text()[:60])
    for key, f in humans.items():
        add(f"retarget/{key}", ["retarget", f, "-o", o / f"{key}.npz"], f, "traceback", o / f"{key}.npz")

    # --- videos ---------------------------------------------------------------------------------------
    notvideo = d / "notvideo.mp4"
    notvideo.write_text("not a video")
    tiny = _video(d / "tiny.avi")
    add("video/not_a_video", ["video", notvideo, "-o", o / "v.npz"], notvideo, "traceback", o / "v.npz")
    add("video/16x12", ["video", tiny, "-o", o / "v.npz"], tiny, "garbage", o / "v.npz")
    add("video/height_0", ["video", tiny, "-o", o / "v.npz", "--height", 0], "--height", "traceback", o / "v.npz")
    add("video/height_negative", ["video", tiny, "-o", o / "v.npz", "--height", -1.7], "--height", "garbage")
    add("video/focal_negative", ["video", tiny, "-o", o / "v.npz", "--focal", -500], "--focal", "garbage")

    # --- outputs that would destroy inputs ------------------------------------------------------------
    own = root / "own"
    own.mkdir(exist_ok=True)
    m_in = own / "m.npz"
    m_in.write_bytes(SAMPLE.read_bytes())
    h_in = _amass(own / "h.npz")
    add("out/convert_onto_input", ["motion", "convert", m_in, m_in], m_in, "output")
    add("out/render_onto_input", ["motion", "render", m_in, "-o", m_in], m_in, "output")
    add("out/render_wrong_ext", ["motion", "render", m_in, "-o", o / "r.avi"], "r.avi", "output", o / "r.avi")
    add("out/retarget_onto_input", ["retarget", h_in, "-o", h_in], h_in, "output")
    add("out/retarget_report_is_out", ["retarget", h_in, "-o", o / "r.npz", "--report", o / "r.npz"], "r.npz",
        "output", o / "r.npz")
    add("out/retarget_preview_is_input", ["retarget", h_in, "-o", o / "r.npz", "--preview", h_in], h_in, "output",
        o / "r.npz")
    add("out/retarget_folder_onto_itself", ["retarget", own, "-o", own, "--overwrite"], own, "output")
    add("out/video_onto_input", ["video", tiny, "-o", tiny], tiny, "output")
    add("out/video_report_is_out", ["video", tiny, "-o", o / "v.npz", "--report", o / "v.npz"], "v.npz", "output",
        o / "v.npz")
    add("out/video_wrong_ext", ["video", tiny, "-o", o / "v.json"], "v.json", "output", o / "v.json")
    add("out/train_out_is_a_file", ["train", "experts", "--motions", m_in, "--out", m_in], m_in, "output")
    add("out/eval_json_is_motions", ["eval", "--method", "z=zero", "--motions", m_in, "--json", m_in], m_in, "output")

    # --- a run folder and policies ----------------------------------------------------------------------
    run = REPO / "runs" / "rpg_fight"
    kick = run / "experts" / "kick" / "policy.pt"
    add("out/export_onto_policy", ["deploy", "export", run, "--skill", "kick", "-o", kick], kick, "output")
    add("out/export_into_run", ["deploy", "export", run, "--skill", "kick", "-o", run / "experts" / "kick" /
                                "kick.onnx"], "kick.onnx", "output", run / "experts" / "kick" / "kick.onnx")
    add("export/missing_folder", ["deploy", "export", root / "nope", "-o", o / "x.onnx"], "nope", "traceback",
        o / "x.onnx")
    bad_pt = hostile_checkpoint(d / "hostile.pt", marker)
    add("checkpoint/eval", ["eval", "--method", f"x={bad_pt}", "--motions", m_in, "--n", 1], bad_pt, "checkpoint")
    add("checkpoint/deploy_sim", ["deploy", "sim", "--policy", bad_pt, "--duration", 0.1], bad_pt, "checkpoint")
    add("checkpoint/deploy_export", ["deploy", "export", bad_pt, "-o", o / "h.onnx"], bad_pt, "checkpoint",
        o / "h.onnx")
    gate_run = REPO / "runs" / "rpg_gate_stand"
    add("checkpoint/locomotion", ["deploy", "sim", "--policy", gate_run, "--locomotion", bad_pt, "--duration", 0.1],
        bad_pt, "checkpoint")
    junk_pt = d / "junk.pt"
    junk_pt.write_bytes(b"\x80\x02junk")
    add("checkpoint/junk", ["deploy", "export", junk_pt, "-o", o / "j.onnx"], junk_pt, "traceback", o / "j.onnx")
    init_yaml = d / "init_from.yaml"
    init_yaml.write_text(f"init_from: {bad_pt}\nnum_envs: 2\niterations: 1\n")
    add("checkpoint/init_from", ["train", "experts", "--motions", m_in, "--out", o / "init", "--config", init_yaml],
        bad_pt, "checkpoint", o / "init")

    # --- configs and options ------------------------------------------------------------------------------
    configs = {"save_interval_0": "save_interval: 0\n", "ppo_5": "ppo: 5\n",
               "negative_lr": "ppo: {learning_rate: -1}\n", "num_envs_many": "num_envs: many\n",
               "malformed": "ppo: {learning_rate: [\n",
               "list": "- num_envs\n", "unknown": "num_env: 3\n"}
    for key, text in configs.items():
        f = d / f"cfg_{key}.yaml"
        f.write_text(text)
        add(f"config/train_{key}", ["train", "experts", "--motions", m_in, "--out", o / f"cfg_{key}", "--config", f],
            f, "config", o / f"cfg_{key}")
    sim_fast = d / "sim_fast.yaml"
    sim_fast.write_text("sim_dt: fast\n")
    add("config/eval_sim_dt_fast", ["eval", "--method", "z=zero", "--motions", m_in, "--config", sim_fast], sim_fast,
        "config")
    binary_cfg = d / "binary.yaml"
    binary_cfg.write_bytes(b"\xff\xfe\x00\x81")
    add("config/binary", ["train", "experts", "--motions", m_in, "--out", o / "bin", "--config", binary_cfg],
        binary_cfg, "config", o / "bin")
    add("option/device_cuda", ["train", "experts", "--motions", m_in, "--out", o / "dev", "--device", "cuda:7"],
        "--device", "config", o / "dev")
    add("option/device_bogus", ["train", "experts", "--motions", m_in, "--out", o / "dev", "--device", "gpu"],
        "--device", "config", o / "dev")
    add("option/config_on_resume", ["train", "experts", "--motions", m_in, "--out", o / "res", "--resume", "--config",
                                    sim_fast], "--config", "config", o / "res")
    add("option/iterations_negative", ["train", "experts", "--motions", m_in, "--out", o / "it", "--iterations", -3],
        "--iterations", "garbage", o / "it")
    add("option/render_fps", ["motion", "render", m_in, "-o", o / "f.mp4", "--fps", -5], "--fps", "traceback",
        o / "f.mp4")
    add("option/render_width", ["motion", "render", m_in, "-o", o / "f.mp4", "--width", 0], "--width", "traceback",
        o / "f.mp4")
    add("option/deploy_duration", ["deploy", "sim", "--policy", run, "--duration", -1], "--duration", "garbage")
    add("option/retarget_height", ["retarget", h_in, "-o", o / "hh.npz", "--height", -1], "--height", "garbage",
        o / "hh.npz")
    add("option/retarget_workers", ["retarget", own, "-o", o / "w", "--workers", 0], "--workers", "garbage", o / "w")
    add("option/eval_n", ["eval", "--method", "z=zero", "--motions", m_in, "--n", 0], "--n", "garbage")
    return cases


def plain_pickles(root: Path) -> list[Path]:
    """A valid clip as plain pickles of protocols 0-5 (GMR-style dict of arrays): all must load."""
    from rpgkit.motionlib import load_motion

    m = load_motion(SAMPLE)
    rec = {"fps": float(m.fps), "root_pos": m.root_pos, "root_rot": m.root_quat[:, [1, 2, 3, 0]],
           "dof_pos": m.joint_pos, "local_body_pos": None, "link_body_list": None}
    out = []
    for p in range(6):
        f = root / f"plain_p{p}.pkl"
        f.write_bytes(pickle.dumps(rec, protocol=p))
        out.append(f)
    return out


def disk_cases(root: Path) -> list[Case]:
    """Commands that write, for the disk-full and read-only tests (the fault is injected by the test)."""
    d, o = root / "disk_in", root / "disk_out"
    d.mkdir(parents=True, exist_ok=True)
    m = d / "m.npz"
    m.write_bytes(SAMPLE.read_bytes())
    h = _amass(d / "h.npz")
    cases = [
        Case("convert_npz", ["motion", "convert", str(m), str(o / "c.npz")], "c.npz", "disk", (o / "c.npz",)),
        Case("convert_csv", ["motion", "convert", str(m), str(o / "c.csv")], "c.csv", "disk", (o / "c.csv",)),
        Case("convert_pkl", ["motion", "convert", str(m), str(o / "c.pkl")], "c.pkl", "disk", (o / "c.pkl",)),
        Case("render_png", ["motion", "render", str(m), "-o", str(o / "r.png"), "--width", "32", "--height", "24"],
             "r.png", "disk", (o / "r.png",)),
        Case("retarget", ["retarget", str(h), "-o", str(o / "h_g1.npz")], "h_g1.npz", "disk", (o / "h_g1.npz",)),
        Case("train", ["train", "experts", "--motions", str(m), "--out", str(o / "run"), "--iterations", "1",
                       "--num-envs", "2"], "run", "disk", ()),
    ]
    return cases


__all__ = ["Case", "Payload", "build_corpus", "disk_cases", "plain_pickles", "torch"]
