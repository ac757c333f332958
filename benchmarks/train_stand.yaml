# rpgkit's own stand policy (the pipeline's default locomotion slot): an expert tracking
# rpgkit/assets/stand.npz, trained with `rpgkit train experts --baseline --config benchmarks/train_stand.yaml`.
# Small MLPs (the checkpoint ships in datasets/policies/) and a low initial action noise: standing needs
# little exploration, and 0.8 rad-scale noise makes every early episode a fall.
num_envs: 32
torch_threads: 1
save_interval: 25
env:
  num_threads: 2
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 0.3
