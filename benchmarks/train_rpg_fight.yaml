# The background RPG training of the four fighting skills on the shared 2-core CPU (runs/rpg_fight).
# Paper settings except the MLP width (256-128-64 instead of 512-256-128: the PPO update dominates on a
# CPU core, see benchmarks/train_cpu.yaml).
num_envs: 64
torch_threads: 1
save_interval: 50
env:
  num_threads: 2
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
