# benchmarks/gating_cpu.yaml with the update made cheap enough to hide behind the collection
# (benchmarks/train_throughput.py, "gating, overlap + bf16, physics 1 thread"; docs/training.md, "Throughput"):
# - ppo.overlap: the next rollout is collected by frozen copies while PPO updates (a one-iteration lag);
# - ppo.mixed_precision: bf16 hidden layers in the update, the gate's logits and the value in float32
#   (fast only with AVX512-BF16 or AMX: rpgkit.train.precision.bf16_is_fast; the trainer warns otherwise);
# - physics_threads 1: the other core runs the update.
# Everything that shapes learning (worlds, rewards, networks, epochs, noise, trust region) is gating_cpu.yaml's.
num_envs: 128
save_interval: 25
physics_threads: 1
rewards:
  weights:
    torque_diff: -5.0e-4
ppo:
  critic_hidden_dims: [256, 128, 64]
  init_noise_std: 1.0
  desired_kl: 0.05
  num_learning_epochs: 3
  overlap: true
  mixed_precision: true
