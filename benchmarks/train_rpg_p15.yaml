# Phase 15 (docs/training.md, "Phase 15"): phase 13 (the evaluator's disturbance levels) with the feet's
# position term weighted 3.0 instead of 1.0. Phase 13's switches into the sword fail 3-5 s into its clip, in
# its side lunge, after a switch that left the feet off the sword's wide stance (the lunge from its own
# first frame works: Table I 1.00). At the adaptive sigma of 0.007-0.010 m^2 a foot 0.2 m off earns
# exp(-4) of the term, so stepping back into the stance pays little against the upper body's weight of 4.
# Measured as an A/B at equal env steps against phase 13's own continuation: a copy of runs/rpg's committed
# snapshot at 900 (commit c6b154d) in runs/rpg_p15, its config.yaml given `rewards.weights.feet_pos: 3.0`,
# resumed for 200 iterations (4.9 M env steps), evaluated at model_1100.pt.
# A fresh start from phase 10's snapshot (see train_rpg_p13.yaml):
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p15.yaml --out runs/rpg_p15 --iterations 300 --seed 15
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
rewards:
  weights:
    feet_pos: 3.0
