"""Argument checks of each command, run before any work: one call per command (rules in rpgkit.validate)."""

from __future__ import annotations

from pathlib import Path

from rpgkit.errors import RpgkitError
from rpgkit.validate import check_device, check_outputs, positive

JSON, PNG, MP4 = (".json",), (".png",), (".mp4",)


def _at_least(name: str, value: int | None, low: int) -> None:
    if value is not None and value < low:
        raise RpgkitError(f"{name}: {value} must be >= {low}")


def check_video_args(video, out, report, preview, plot, landmarks, backend, model, height, focal,
                     start=0, stride=1, cutoff=1.0) -> None:
    cache = landmarks if backend != "npz" else None  # a cache is also written; an npz backend only reads it
    check_outputs([video, model, landmarks if backend == "npz" else None],
                  {"--out": out, "--report": report, "--preview": preview, "--plot": plot, "--landmarks": cache},
                  {"--out": (".npz",), "--report": JSON, "--preview": MP4, "--plot": PNG, "--landmarks": (".npz",)})
    positive("--height", height)
    positive("--focal", focal)
    positive("--cutoff", cutoff)
    _at_least("--start", start, 0)
    _at_least("--stride", stride, 1)


def check_retarget_args(input: Path, out, report, preview, body_model, bvh_map, height, workers) -> None:
    folder = input.is_dir()
    bvh_map_file = bvh_map if bvh_map and str(bvh_map).endswith(".json") else None
    check_outputs([input, body_model, bvh_map_file], {"--out": out, "--report": report, "--preview": preview},
                  {"--out": () if folder else (".npz",), "--report": JSON, "--preview": (".mp4", ".png")},
                  folders=("--out",) if folder else ())
    positive("--height", height)
    _at_least("--workers", workers, 1)


def check_render_args(file, out, width, height, fps) -> None:
    check_outputs([file], {"--out": out}, {"--out": (".mp4", ".gif", ".png")})
    _at_least("--width", width, 16)
    _at_least("--height", height, 16)
    positive("--fps", fps)


def check_convert_args(src, dst) -> None:
    check_outputs([src], {"DST": dst})


def check_train_args(out, num_envs, iterations, device, inputs=(), sim=None, gpus=1, resume=False,
                     config=None) -> None:
    out = Path(out)
    if resume and config is not None:  # resuming reads the run's own config.yaml; a silently ignored file misleads
        raise RpgkitError(f"--config {config}: cannot change a run on --resume (it continues with "
                          f"{out / 'config.yaml'}); to change the recipe start a new run with `init_from: {out}`")
    if out.exists() and not out.is_dir():
        raise RpgkitError(f"--out {out}: is an existing file, expected a run folder")
    for src in inputs:
        if src is not None and Path(src).exists() and Path(src).resolve() == out.resolve():
            raise RpgkitError(f"--out {out}: is the input run {src}; choose another folder")
    _at_least("--num-envs", num_envs, 1)
    _at_least("--iterations", iterations, 0)
    check_device("--device", device)
    if sim is not None:
        from rpgkit.sim import SIM_BACKENDS

        if sim not in SIM_BACKENDS:
            raise RpgkitError(f"--sim: unknown backend {sim!r}; valid backends: {list(SIM_BACKENDS)}")
    _at_least("--gpus", gpus, 1)
    if gpus > 1 and (device or "cuda").startswith("cuda"):  # one rank per GPU; --device cpu runs gloo ranks
        import torch

        if torch.cuda.device_count() < gpus:
            raise RpgkitError(f"--gpus {gpus}: torch sees {torch.cuda.device_count()} GPU(s) (use --device cpu for "
                              "CPU ranks)")


def check_eval_args(motions, config, json_out, md_out, video, plots, n, switch_window, sim_dt, delay, friction,
                    obs_noise) -> None:
    check_outputs([motions, config], {"--json": json_out, "--md": md_out, "--video": video, "--plots": plots},
                  {"--json": JSON, "--md": (".md",), "--video": MP4}, folders=("--plots",))
    _at_least("--n", n, 1)
    lo, hi = switch_window
    if not 0.0 <= lo < hi <= 1.0:
        raise RpgkitError(f"--switch-window: {lo} {hi} must satisfy 0 <= a < b <= 1 (fractions of the clip)")
    positive("--sim-dt", sim_dt)
    positive("--delay", delay, allow_zero=True)
    positive("--friction", friction)
    positive("--obs-noise", obs_noise, allow_zero=True)


def check_deploy_sim_args(inputs, video, report, plot, duration, video_fps) -> None:
    check_outputs(inputs, {"--video": video, "--report": report, "--plot": plot},
                  {"--video": MP4, "--report": JSON, "--plot": PNG})
    positive("--duration", duration)
    positive("--video-fps", video_fps)


def check_export_args(run_dir: Path, out) -> None:
    if not run_dir.exists():
        raise RpgkitError(f"{run_dir}: no such run folder or bundle")
    check_outputs([run_dir], {"--out": out}, {"--out": (".onnx",)})
