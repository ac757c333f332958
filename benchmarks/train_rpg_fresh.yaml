# The cost-figure run (issue 16, item 4; docs/training.md, "Cost figure"): today's recipe (phase 13's,
# benchmarks/train_rpg_p13.yaml) from rpgkit's stand policy instead of the line of phases 1-13, so the
# env steps and CPU-hours to each skill's first Table I success >= 0.9 are the figure a new user plans with.
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_fresh.yaml --out runs/rpg_fresh --iterations 400
# then --resume --iterations N, with `rpgkit eval --table tracking --perturb` on model_<iter>.pt as it goes.
# Differences from phase 13, and why:
# - init_from the stand policy (actors; critics fresh) plus the arm feed-forward warm start of phase 2;
# - learning_rate 3e-4 (the adaptive schedule's start; phase 13's 1e-4 was for a converged policy).
num_envs: 256
torch_threads: 1
save_interval: 10
init_from: rpgkit/assets/stand.pt
feedforward_init: upper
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
domain_rand:
  ctrl_delay_substeps: [0, 4]
  push_interval_s: [1.0, 3.0]
  push_max_lin_vel: 0.3
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 3.0e-4
  entropy_coef: 0.0
  num_steps_per_env: 96
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
