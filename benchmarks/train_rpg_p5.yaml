# Phase 5 of runs/rpg (docs/training.md, "The trust region and the one-iteration lag"): the committed
# phase-4 snapshot (iteration 344) continued on the feet-cleaned clips with the critic on its own fixed
# rate and PPO's ratio taken against the update-start policy (ablations H-J, benchmarks/results/ablation_lag.md):
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p5.yaml --out runs/rpg_p5 --iterations N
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
