# Ablation G (docs/training.md, "sliding feet"): the phase-3 experts (runs/rpg at iteration 260, commit e6d8649,
# kept locally as runs/rpg_p3) on one clip, raw or feet-cleaned; otherwise as bf16_off.yaml (ablation C, float32).
num_envs: 64
torch_threads: 1
save_interval: 50
init_from: runs/rpg_p3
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
