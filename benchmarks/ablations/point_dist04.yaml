# Ablation F (docs/training.md, "terminations"): as bf16_off.yaml with a 3D limit of 0.4 m on the torso's and
# every end effector's error (env.point_dist_limit; the evaluator's success rule checks the same points).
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
  point_dist_limit: 0.4
sampling:
  mode: adaptive
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 1.0e-4
  num_steps_per_env: 96
  overlap: true
  mixed_precision: false
