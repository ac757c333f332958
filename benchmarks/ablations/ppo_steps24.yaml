# Ablation A (docs/training.md, "PPO for few worlds"): the runs/rpg recipe with 64 worlds on one expert,
# i.e. the per-expert share of the 256-world four-skill run: 64 x 24 = 1,536 samples per update.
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
sampling:
  mode: adaptive
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 1.0e-4  # the runs/rpg experts sit near the adaptive floor; 1e-3 would kick them first
  overlap: false
  num_steps_per_env: 24
