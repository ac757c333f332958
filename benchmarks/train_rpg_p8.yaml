# Phase 8 of runs/rpg (docs/training.md, "The runs"): phase 7's recipe, with transitions drawn towards the
# pairs that fail (rpg.target_sampling: adaptive, rpgkit.train.sampling.TargetSampler). After phase 7 the
# weak transitions were into the sword (from the jump and the punch: Table II 0.05) and into the punch and
# the kick (0.25-0.70); under U(M) those pairs got a sixteenth of the transitions each. Every expert
# starts from phase 7 (runs/rpg at iteration 372, actors and critics):
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p8.yaml --out runs/rpg_p8 --iterations N --seed 8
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
  point_dist_limit: 0.35
sampling:
  mode: adaptive
rpg:
  target_sampling: adaptive
  target_uniform_share: 0.3
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 1.0e-4
  num_steps_per_env: 96
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
