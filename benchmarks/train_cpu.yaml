# TrainConfig overrides for learning on a small shared CPU (benchmarks/train_learning_curve.py).
# Only the network width differs from the paper's setting: 512-256-128 MLPs make the PPO update ~4x
# the cost of the physics on one CPU core; 256-128-64 halves the wall time per iteration.
num_envs: 64
torch_threads: 1
save_interval: 100
env:
  num_threads: 2
ppo:
  actor_hidden_dims: [256, 128, 64]
  critic_hidden_dims: [256, 128, 64]
