# Phase 12 (docs/training.md, "Phase 12"): phase 10's recipe with failure-adaptive switch
# timing. The evaluator's Table II falls of runs/rpg at 343 cluster at the moments a transition leaves
# its source clip (every punch -> sword trial that left the punch between 2.36 and 3.20 s failed, most of
# them about 3 s later in the sword; none of the 12 others), which the paper's constant p_trans visits as
# rarely as the easy ones. rpg.switch_timing: adaptive raises the rate there (up to 4x) and lowers it elsewhere, the mean
# rate unchanged.
# The measured run is an A/B against phase 10's own continuation from 343: a copy of runs/rpg's committed
# snapshot at 343 (commit 24b62b8) in runs/rpg_p12, its config.yaml given `rpg.switch_timing: adaptive`,
# then `rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml --out runs/rpg_p12 --resume`
# (the same optimizer, normalizer, curricula and seed as phase 10's `--resume`; only the switch timing
# differs). This file is the same recipe for a fresh start from that snapshot (critics included):
# copy runs/rpg/experts/<skill>/latest.pt of commit 24b62b8 to runs/rpg_p10_343/experts/<skill>/, then
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p12.yaml --out runs/rpg_p12 --iterations 300 --seed 12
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
  switch_timing: adaptive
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
