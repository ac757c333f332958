# Ablation C (docs/training.md, "bf16 update"): the runs/rpg punch expert (phase 3, iteration 260) on the punch
# clip alone, 64 worlds, the phase-3 batch (96 steps per world, overlap), float32 update. Pair: bf16_on.yaml.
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
