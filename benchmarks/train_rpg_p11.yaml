# Phase 11 of runs/rpg (docs/training.md, "The runs"): phase 10's recipe with a 2.5 ms physics step
# (env.sim_dt 0.0025, decimation 8) instead of 5 ms, the control delay range kept at 0-10 ms. In the
# training env, phase 9's experts at iterations 450 and 640 end 0.07 and 0.06 of their transitions
# (deterministic actions, benchmarks/switch_terminations.py), but the evaluator's 1 kHz explicit PD loop
# gives them Table II 0.75 and 0.56: the gap is between the simulators. Same start (phase 9 at 450)
# and length (190 iterations) as phase 10, so the two differ only in the physics step:
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p11.yaml --out runs/rpg_p11 --iterations 190 --seed 10
num_envs: 256
torch_threads: 1
save_interval: 10
# runs/rpg_p9's model_*.pt files are local (git ignores them); a fresh checkout has the same actors, without
# their critics, as `init_from: runs/rpg_p9_450`, and phase 10's own continuation in runs/rpg (--resume).
init_from_skills:
  jump: runs/rpg_p9/experts/jump/model_450.pt
  punch: runs/rpg_p9/experts/punch/model_450.pt
  sword: runs/rpg_p9/experts/sword/model_450.pt
  kick: runs/rpg_p9/experts/kick/model_450.pt
env:
  sim_dt: 0.0025
  decimation: 8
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
  ctrl_delay_substeps: [0, 4]  # 0-10 ms, as phase 10's [0, 2] at 5 ms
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
