"""``rpgkit train experts`` (and, added by the gating engineer, ``rpgkit train gating``)."""

from __future__ import annotations

from pathlib import Path

import typer

from rpgkit.commands._checks import check_train_args
from rpgkit.commands._common import skill_list, user_errors


def register(app: typer.Typer) -> None:
    train_app = typer.Typer(help="Train RPG expert and gating policies.", no_args_is_help=True)
    app.add_typer(train_app, name="train")

    @train_app.command("experts")
    def experts(
        motions: str = typer.Option(..., help="Reference motions: YAML manifest, folder, or motion file."),
        out: Path = typer.Option(..., help="Run folder (config.yaml, experts/<skill>/*.pt, tb/, metrics.csv)."),
        num_envs: int = typer.Option(None, help="Parallel simulated worlds (default from config: 64)."),
        iterations: int = typer.Option(None, help="PPO iterations (ppo.num_steps_per_env control steps per world)."),
        baseline: bool = typer.Option(
            False, help="ASAP-style baseline: independent single-skill experts, no RPG transitions or time jumps."
        ),
        config: Path = typer.Option(None, help="YAML with TrainConfig fields to override."),
        seed: int = typer.Option(None, help="Random seed."),
        resume: bool = typer.Option(False, help="Continue the run in --out from its latest checkpoints."),
        device: str = typer.Option(None, help="cpu or cuda (networks and env tensors; with --sim mjx also physics)."),
        sim: str = typer.Option(None, help="Physics backend: cpu (MuJoCo threads, default) or mjx (MJX/JAX, GPU)."),
        gpus: int = typer.Option(
            1, help="Data-parallel processes, one per GPU (torchrun; --num-envs worlds each). With --device cpu: "
            "CPU processes on gloo.",
        ),
    ) -> None:
        """Train one expert per skill with the paper's policy-transition and time-jump randomization."""
        with user_errors():
            import dataclasses
            import os
            import sys

            from rpgkit.train.config import TrainConfig
            from rpgkit.train.distributed import launch
            from rpgkit.train.runner import train_experts

            check_train_args(out, num_envs, iterations, device, [motions, config], sim=sim, gpus=gpus, resume=resume,
                             config=config)
            if gpus > 1 and "WORLD_SIZE" not in os.environ:  # this process launches the ranks (each reruns us)
                raise typer.Exit(launch(gpus, sys.argv[1:]))
            cfg = TrainConfig.from_yaml(config) if config is not None else TrainConfig()
            changes = {
                k: v
                for k, v in dict(
                    num_envs=num_envs, iterations=iterations, seed=seed, device=device, sim_backend=sim
                ).items()
                if v is not None
            }
            cfg = cfg.replace(**changes)
            if baseline:
                cfg = cfg.replace(rpg=dataclasses.replace(cfg.rpg, enabled=False))
            runner = train_experts(motions, out, cfg, resume=resume)
            if not runner.dist.is_main:
                return
            typer.echo(
                f"trained {len(runner.skills)} experts ({', '.join(runner.skills)}) for "
                f"{runner.iteration} iterations, {runner.env_steps} env steps in {runner.wall_s:.0f} s; "
                f"checkpoints in {out / 'experts'}"
            )

    @train_app.command("average")
    def average(
        run: Path = typer.Option(..., help="Expert run folder with model_<it>.pt checkpoints (`train experts --out`)."),
        first: int = typer.Option(..., "--from", help="First iteration to average (inclusive)."),
        last: int = typer.Option(..., "--to", help="Last iteration to average (inclusive)."),
        every: int = typer.Option(1, help="Take every n-th saved checkpoint in the range."),
        out: Path = typer.Option(..., help="New run folder: experts/<skill>/policy.pt and config.yaml."),
    ) -> None:
        """Average each expert's actor weights over a range of its checkpoints (stochastic weight averaging)."""
        with user_errors():
            from rpgkit.policy.averaging import write_averaged_run

            done = write_averaged_run(run, out, first, last, every)
            for skill, its in done.items():
                typer.echo(f"{skill}: mean of {len(its)} checkpoints, iterations {its[0]}..{its[-1]}")
            typer.echo(f"averaged experts in {out / 'experts'}")

    @train_app.command("gating")
    def gating(
        experts: Path = typer.Option(..., help="Expert run folder (`rpgkit train experts --out`)."),
        out: Path = typer.Option(..., help="Gating run folder (config.yaml, gating/*.pt bundles, tb/, metrics.csv)."),
        num_envs: int = typer.Option(None, help="Parallel simulated worlds (default 64)."),
        iterations: int = typer.Option(None, help="PPO iterations (ppo.num_steps_per_env control steps per world)."),
        config: Path = typer.Option(None, help="YAML with GatingConfig fields to override."),
        motions: Path = typer.Option(None, help="Reference motions (default: the expert run's stored motions)."),
        skills: str = typer.Option(None, help="Comma-separated subset of the experts (default: all)."),
        seed: int = typer.Option(None, help="Random seed."),
        resume: bool = typer.Option(False, help="Continue the gating run in --out."),
    ) -> None:
        """Train the RPG gate over frozen experts (softmax over 2N upper/lower weights, w^g reward)."""
        with user_errors():
            from rpgkit.train.gating_runner import GatingConfig, train_gating

            check_train_args(out, num_envs, iterations, None, [experts, motions, config], resume=resume, config=config)
            cfg = GatingConfig.from_yaml(config) if config is not None else GatingConfig()
            changes = {k: v for k, v in dict(num_envs=num_envs, iterations=iterations, seed=seed).items()
                       if v is not None}
            cfg = GatingConfig.from_dict({**cfg.to_dict(), **changes})
            chosen = skill_list(skills)
            runner = train_gating(experts, out, cfg, motions=motions, skills=chosen, resume=resume)
            typer.echo(f"trained the gate over {len(runner.policy.skills)} experts ({', '.join(runner.policy.skills)}) "
                       f"for {runner.iteration} iterations, {runner.env_steps} env steps in {runner.wall_s:.0f} s; "
                       f"bundle {out / 'gating' / 'latest.pt'}")
