# Phase 4 of runs/rpg (docs/training.md, "Reference feasibility: sliding feet"): the committed runs/rpg
# (phase 3, iteration 590) continued on the feet-cleaned clips, otherwise the phase-3 recipe:
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p4.yaml --out runs/rpg_p4 --iterations N
# (ablation G, benchmarks/results/ablation_feet_clean.md: trained on the cleaned punch / sword clips the
# worst 0.5 s tracking error falls 0.55 -> 0.47 m and 0.50 -> 0.43 m at equal env steps). Run once on
# 2026-12-20 (344 iterations, 8.48 M env steps); its snapshot replaced runs/rpg, so continue it with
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
