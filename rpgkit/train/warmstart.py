"""Reference feed-forward warm start: teach the actors to aim chosen joints at the reference.

The paper's action is ``q* = q_default + 0.25 a``: to track a clip the actor must learn to output
``(q_ref - q_default) / 0.25`` on every joint from the ``ref_joint_pos`` part of its observation, and
PPO learns that identity map slowly. Measured on the experts of ``runs/rpg_fight_stand`` in the
training env (``termination: relative``), 100 % of the punch and 90 % of the sword terminations were
hands more than 0.25 m off the reference height; replacing only the 8 arm actions by the reference
made punch episodes 6x longer (19 -> 122 control steps per termination).

``distill_reference_feedforward`` regresses each expert's action mean onto a target that equals its
own current output, except on ``joints`` where it is the reference's ``ref_joint_pos / action_scale``
(PD on the reference). States come from rollouts of that target policy (the robot goes where the new
policy will take it, DAgger-style), so the actors keep their balance and gain the feed-forward.
The action space, observations, network and checkpoint format stay the paper's; RL continues from
there.
"""

from __future__ import annotations

import torch

from rpgkit.errors import RpgkitError
from rpgkit.robot import g1

# Joint groups a warm start may aim at the reference (23-DOF ASAP order).
JOINT_GROUPS = {
    "upper": tuple(range(len(g1.LOWER_BODY_JOINTS_23), len(g1.JOINT_NAMES_23))),  # the 8 arm joints
    "all": tuple(range(len(g1.JOINT_NAMES_23))),
}


def _slice_of(layout, name: str) -> slice:
    off = 0
    for n, k in layout:
        if n == name:
            return slice(off, off + k)
        off += k
    raise RpgkitError(f"observation layout has no {name!r} term; terms: {[n for n, _ in layout]}")


@torch.no_grad()
def _target_actions(runner, obs, skill, joints: torch.Tensor, ref_sl: slice, scale: float) -> torch.Tensor:
    a = runner.act(obs, skill, stochastic=False)[0].clone()
    a[:, joints] = obs["policy"][:, ref_sl][:, joints] / scale
    return a


def distill_reference_feedforward(
    runner,
    group: str,
    rollouts: int = 8,
    epochs: int = 30,
    batch_size: int = 1024,
    learning_rate: float = 1e-3,
) -> dict[str, float]:
    """Warm-start ``runner``'s experts (a ``MultiExpertRunner``) with the reference feed-forward on ``group``.

    Args:
        group: ``upper`` (arms) or ``all`` (every joint).
        rollouts: rollouts of ``ppo.num_steps_per_env`` steps in every world that provide the states.
        epochs / batch_size / learning_rate: the regression (Adam on the actor MLP; the observation
            normalizer is kept).

    Returns: per skill, the mean squared action error on the warm-start states before and after.
    """
    if group not in JOINT_GROUPS:
        raise RpgkitError(f"feedforward_init: unknown joint group {group!r}; valid groups: {sorted(JOINT_GROUPS)}")
    env = runner.env
    if env.num_actions != len(g1.JOINT_NAMES_23):
        raise RpgkitError(f"feedforward_init supports the 23-DOF G1, this run has {env.num_actions} joints")
    joints = torch.tensor(JOINT_GROUPS[group], device=runner.device)
    ref_sl = _slice_of(env.obs_layout["policy"], "ref_joint_pos")
    scale = float(env.robot.action_scale)
    obs_buf, target_buf, skill_buf = [], [], []
    obs = env.get_observations()
    for _ in range(rollouts * runner.cfg.ppo.num_steps_per_env):
        skill = env.skill.clone()
        a = _target_actions(runner, obs, skill, joints, ref_sl, scale)
        obs_buf.append(obs["policy"].clone())
        target_buf.append(a)
        skill_buf.append(skill)
        obs = env.step(a)[0]
    policy_obs = torch.cat(obs_buf)
    targets = torch.cat(target_buf)
    skills = torch.cat(skill_buf)
    report = {}
    gen = torch.Generator(device=runner.device).manual_seed(runner.cfg.seed)
    for m, alg in enumerate(runner.algs):
        ids = torch.nonzero(skills == m).flatten()
        if len(ids) == 0:
            continue
        actor = alg.actor
        x, y = policy_obs[ids], targets[ids]

        def mean_action(batch, actor=actor):
            return actor.mlp(actor.obs_normalizer(batch))[..., : env.num_actions]

        with torch.no_grad():
            before = float(((mean_action(x) - y) ** 2).mean())
        opt = torch.optim.Adam(actor.mlp.parameters(), lr=learning_rate)
        actor.train()
        for _ in range(epochs):
            perm = torch.randperm(len(ids), generator=gen, device=runner.device)
            for k in range(0, len(ids), batch_size):
                sel = perm[k : k + batch_size]
                loss = ((mean_action(x[sel]) - y[sel]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
        with torch.no_grad():
            after = float(((mean_action(x) - y) ** 2).mean())
        report[runner.skills[m]] = {"mse_before": before, "mse_after": after, "samples": len(ids)}
    return report
