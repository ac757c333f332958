# Phase 9 of runs/rpg (docs/training.md, "The runs"): phase 8's recipe, with a 0.5 s grace window after
# every transition (rpg.switch_grace: only a fall ends the episode then, not the tracking checks). In
# phase 8's env, 27 % of all transitions ended at their first control step (72 % of the failures after a
# switch: the new reference's frame 0 was more than env.point_dist_limit from a hand or the torso), so
# the experts never practised the recoveries that Table II asks for. Every expert starts from phase 8
# (runs/rpg at iteration 708, actors and critics):
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p9.yaml --out runs/rpg_p9 --iterations N --seed 9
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
  switch_grace: 0.5
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
  learning_rate: 1.0e-4
  num_steps_per_env: 96
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
