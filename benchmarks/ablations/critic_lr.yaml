# Ablation I (docs/training.md, "the critic's rate"): the phase-4 sword expert (runs/rpg, iteration 344) on its cleaned clip,
# float32 update, the critic at a fixed 1e-3 (ppo.critic_learning_rate; the actor keeps the adaptive rate). Same seed, same env steps.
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
  learning_rate: 1.0e-4
  num_steps_per_env: 96
  overlap: true
  mixed_precision: false
  desired_kl: 0.01
  critic_learning_rate: 1.0e-3
