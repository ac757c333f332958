# Phase 14 (docs/training.md, "Phase 13"): phase 13 (the evaluator's disturbance levels) with
# `rpg.hold_target: true`: a world that a drawn transition switched keeps its new skill until that clip
# ends, as the evaluator's Table II trial plays b to its end. With the paper's p_trans = 0.005 a
# transition's clip is left again within 3 s in 1 - exp(-150 * 0.005) = 53 % of the cases, before the
# moment where most of runs/rpg's evaluator falls happen (2-3 s after the switch: punch -> sword fell
# 3.0-3.2 s into the sword).
# Measured as an A/B beside phase 13: a copy of the same snapshot at 343 in runs/rpg_p14, its config.yaml
# given phase 13's domain_rand and `rpg.hold_target: true`, resumed, evaluated at model_620.pt.
# A fresh start from that snapshot (see train_rpg_p13.yaml):
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p14.yaml --out runs/rpg_p14 --iterations 300 --seed 14
num_envs: 256
torch_threads: 1
save_interval: 10
init_from_skills:
  jump: runs/rpg_p10_343/experts/jump/latest.pt
  punch: runs/rpg_p10_343/experts/punch/latest.pt
  sword: runs/rpg_p10_343/experts/sword/latest.pt
  kick: runs/rpg_p10_343/experts/kick/latest.pt
env:
  num_threads: 1
  termination: relative
  reset_joint_noise: 0.05
  reset_root_vel_noise: 0.1
  penalty_scale_start: 0.5
  point_dist_limit: 0.35
sampling:
  mode: adaptive
rpg:
  target_sampling: adaptive
  target_uniform_share: 0.3
  switch_grace: 0.5
  hold_target: true
domain_rand:
  # the evaluator's --perturb levels (rpgkit.eval.perturb): 0-20 ms control delay, a push of up to
  # +-0.3 m/s every 1-3 s (BeyondMimic pushes +-0.5 m/s every 1-3 s); the rest stays PBHC's
  ctrl_delay_substeps: [0, 4]
  push_interval_s: [1.0, 3.0]
  push_max_lin_vel: 0.3
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 1.0e-4
  entropy_coef: 0.0
  num_steps_per_env: 96
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
