# Ablation L (docs/training.md, "The kick's clip"): the phase-5 kick expert (runs/rpg, iteration 696, trained
# on PBHC Side_kick) alone on ASAP's kick clip (datasets/manifests/rpg_kick_asap_clean.yaml), 64 worlds,
# serial (one core), seed 1, with the phase-6 recipe (benchmarks/train_rpg_p6.yaml, serial):
#   rpgkit train experts --motions datasets/manifests/rpg_kick_asap_clean.yaml --config benchmarks/ablations/kick_asap.yaml \
#       --out runs/abl_kick_asap --iterations 165 --seed 1  # then --resume --iterations 165 ...
num_envs: 64
torch_threads: 1
save_interval: 55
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
