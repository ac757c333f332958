# Phase 10 of runs/rpg (docs/training.md, "The runs"): phase 9's recipe without the entropy bonus.
# Over phase 9 the action noise rose from 0.30 to 0.36-0.40 (entropy_coef 0.01) while Table II fell
# from 0.75 at iteration 450 to 0.56 at 640; this phase restarts from phase 9 at 450 (actors and
# critics of model_450.pt) with entropy_coef 0, for the same 190 iterations, to see which it was:
#   rpgkit train experts --motions datasets/manifests/rpg_fight_clean.yaml \
#       --config benchmarks/train_rpg_p10.yaml --out runs/rpg_p10 --iterations 190 --seed 10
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
  entropy_coef: 0.0
  num_steps_per_env: 96
  overlap: true
  overlap_ratio: start
  critic_learning_rate: 1.0e-3
