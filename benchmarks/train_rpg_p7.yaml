# Phase 7 of runs/rpg (docs/training.md, "The runs"): the kick skill is now ASAP's kick clip
# (datasets/manifests/rpg_fight_clean.yaml since 2026-12-22). Jump, punch and sword start from phase 6
# (runs/rpg_p6 at iteration 476, benchmarks/train_rpg_p6.yaml), the kick from ablation L's expert
# (runs/abl_kick_asap at iteration 422, benchmarks/ablations/kick_asap.yaml: the phase-5 kick trained 2.59 M
# env steps on that clip alone); both source runs are local, their results in benchmarks/results/.
# Otherwise as phase 6:
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p7.yaml --out runs/rpg_p7 --iterations N --seed 7
# Its snapshot replaces runs/rpg; continue it with
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml --out runs/rpg --iterations N --resume
num_envs: 256
torch_threads: 1
save_interval: 10
init_from: runs/rpg_p6
init_from_skills:
  kick: runs/abl_kick_asap
env:
  num_threads: 1
  termination: relative
  reset_joint_noise: 0.05
  reset_root_vel_noise: 0.1
  penalty_scale_start: 0.5
  point_dist_limit: 0.35
sampling:
  mode: adaptive
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 1.0e-4
  num_steps_per_env: 96
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
