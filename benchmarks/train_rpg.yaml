# The RPG expert recipe for a 2-core CPU (runs/rpg): the paper's observations (715/836), reward table,
# asymmetric PPO and RPG randomization, plus the sample-efficiency choices of docs/training.md:
# - init_from: each expert starts from the expert of its skill in runs/rpg_fight_stand (6.4 M env steps
#   from the stand policy; sword restarts on the new Bandai slash clip from the old sword expert);
# - termination: relative (BeyondMimic-style anchor height/orientation and end-effector height errors)
#   instead of tilt + body-distance curriculum;
# - sampling: adaptive start bins (1 s) with a 20 % uniform share; small reset perturbations;
# - 256-128-64 MLPs (the warm start's widths; the paper's 512-256-128 costs ~2x per update on a CPU).
num_envs: 256
torch_threads: 1
save_interval: 25
init_from: runs/rpg_fight_stand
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
  overlap: true
