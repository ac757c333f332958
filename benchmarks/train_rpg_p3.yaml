# Phase 3 of runs/rpg (docs/training.md): phase 2 (runs/rpg at iteration 650, kept locally as
# runs/rpg_phase2) continued with the PPO batch the "PPO for few worlds" ablation chose: 96 control
# steps per world per update instead of 24, so each of the four experts (64 of the 256 worlds each)
# updates on ~6,100 samples in mini-batches of ~1,500, not ~1,500 in mini-batches of ~380
# (benchmarks/ablations/ppo_steps{24,96}.yaml; at equal env steps on the punch clip: no fall in the
# evaluator 1/1 vs 0/1, global body error 124 vs 182 mm, perturbed no-fall 0.35 vs 0.05).
# Everything else as benchmarks/train_rpg_ff.yaml (actors and critics carry over through init_from).
num_envs: 256
torch_threads: 1
save_interval: 10
init_from: runs/rpg_phase2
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
  learning_rate: 1.0e-4  # the phase-2 experts sat at the adaptive floor (1e-5); 1e-3 would kick them first
  num_steps_per_env: 96
  overlap: true
