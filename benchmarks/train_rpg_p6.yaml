# Phase 6 of runs/rpg (docs/training.md, "The jump stands still (ablation K)"): the committed phase-5
# snapshot (iteration 696) continued with a 3D limit of 0.35 m on the torso and end effectors
# (env.point_dist_limit, the evaluator's success threshold), which made the jump expert jump in ablation K
# (benchmarks/results/ablation_jump.md). Otherwise as benchmarks/train_rpg_p5.yaml:
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p6.yaml --out runs/rpg_p6 --iterations N --seed 6
# Its snapshot replaces runs/rpg; continue it with
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml --out runs/rpg --iterations N --resume
num_envs: 256
torch_threads: 1
save_interval: 10
init_from: runs/rpg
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
