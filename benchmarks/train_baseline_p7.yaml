# runs/baseline: the ASAP-style baseline (`--baseline`: independent single-skill experts, no RPG
# transitions or time jumps) at the same env steps per expert as phase 7 of runs/rpg, from the same start
# (jump, punch and sword from runs/rpg_p6 at iteration 476, the kick from runs/abl_kick_asap) and with the
# same recipe (benchmarks/train_rpg_p7.yaml), so the two differ only in the RPG randomization of their last
# 372 iterations (9.14 M env steps):
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml --baseline \
#       --config benchmarks/train_baseline_p7.yaml --out runs/baseline --iterations 372 --seed 7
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
