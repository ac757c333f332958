# Ablation K (docs/training.md, "the jump stands still"): the phase-5 jump expert (runs/rpg, iteration 696)
# alone on its cleaned clip, 64 worlds, serial (one core), 1.01 M and 2.03 M env steps, seed 1;
# as jump_control.yaml with a 3D limit of 0.35 m on the torso and end effectors (env.point_dist_limit, the evaluator's success threshold).
#   rpgkit train experts --motions datasets/manifests/rpg_jump_clean.yaml --config benchmarks/ablations/jump_point_dist035.yaml \
#       --out runs/abl_jump_point_dist035 --iterations 165 --seed 1  # then --resume --iterations 165 (2.03 M)
num_envs: 64
torch_threads: 1
save_interval: 50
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
  critic_learning_rate: 1.0e-3
