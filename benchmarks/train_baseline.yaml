# runs/baseline: the ASAP-style baseline (`--baseline`: independent single-skill experts, no RPG
# transitions or time jumps) from the same start as runs/rpg's phase 6 (phase 5 at iteration 696, commit
# f6b7c17) for the env steps of runs/rpg's phases 6 + 7 together (476 + 372 = 848 iterations, 20.8 M env
# steps per run), with phase 7's recipe (benchmarks/train_rpg_p7.yaml: point_dist_limit 0.35, the kick on
# ASAP's kick clip). The two then differ only in the RPG randomization of those 848 iterations (and the
# kick's route: runs/rpg's kick took Side_kick in phase 6 and ablation L's 2.6 M single-clip steps).
# The start is a committed snapshot in git history:
#   mkdir -p /tmp/p5 && git archive f6b7c17 runs/rpg | tar -x -C /tmp/p5 && mv /tmp/p5/runs/rpg runs/rpg_p5
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml --baseline \
#       --config benchmarks/train_baseline.yaml --out runs/baseline --iterations 848 --seed 7
num_envs: 256
torch_threads: 1
save_interval: 10
init_from: runs/rpg_p5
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
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
