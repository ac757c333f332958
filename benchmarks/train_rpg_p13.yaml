# Phase 13 (docs/training.md, "Phase 13"): phase 10's recipe with the domain randomization raised to the
# levels of the evaluator's perturbation preset. Phase 10's pushes (0.1 m/s every 5-10 s, PBHC's) are a
# third of what `rpgkit eval --perturb` applies (0.3 m/s every 1-3 s), its control delay (0-10 ms) at most
# half of the preset's 20 ms, and its perturbed Table I fell with training (jump 0.80 -> 0.45, punch 0.65 -> 0.15 from
# iteration 343 to 620) while the nominal one stayed at 1.00.
# The measured run is an A/B against phase 10's own continuation from 343: a copy of runs/rpg's committed
# snapshot at 343 (commit 24b62b8) in runs/rpg_p13, its config.yaml given the domain_rand below, then
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml --out runs/rpg_p13 --resume
# (the same optimizer, normalizer, curricula and seed as phase 10's `--resume`), evaluated at model_620.pt.
# This file is the same recipe for a fresh start from that snapshot (critics included):
# copy runs/rpg/experts/<skill>/latest.pt of commit 24b62b8 to runs/rpg_p10_343/experts/<skill>/, then
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p13.yaml --out runs/rpg_p13 --iterations 300 --seed 13
num_envs: 256
torch_threads: 1
save_interval: 10
init_from_skills:
  jump: runs/rpg_p10_343/experts/jump/latest.pt
  punch: runs/rpg_p10_343/experts/punch/latest.pt
  sword: runs/rpg_p10_343/experts/sword/latest.pt
  kick: runs/rpg_p10_343/experts/kick/latest.pt
env:
  num_threads: 1
  termination: relative
  reset_joint_noise: 0.05
  reset_root_vel_noise: 0.1
  penalty_scale_start: 0.5
  point_dist_limit: 0.35
sampling:
  mode: adaptive
rpg:
  target_sampling: adaptive
  target_uniform_share: 0.3
  switch_grace: 0.5
domain_rand:
  # the evaluator's --perturb levels (rpgkit.eval.perturb): 0-20 ms control delay, a push of up to
  # +-0.3 m/s every 1-3 s (BeyondMimic pushes +-0.5 m/s every 1-3 s); the rest stays PBHC's
  ctrl_delay_substeps: [0, 4]
  push_interval_s: [1.0, 3.0]
  push_max_lin_vel: 0.3
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 1.0e-4
  entropy_coef: 0.0
  num_steps_per_env: 96
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
