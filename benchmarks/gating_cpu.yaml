# GatingConfig for the CPU evidence run (benchmarks/gating_combo.py, benchmarks/gating_vs_fixed.py, docs/gating_*).
# Paper w^g weights except torque_diff: at the paper's -0.5 on ||tau_t - tau_{t-1}||^2 [N^2 m^2] the
# term alone measured -8.6 per control step on the rpg_fight experts, 200x all tracking terms together
# (+0.04), so PPO sees nothing else; -5e-4 brings it to the tracking terms' scale.
# 128 worlds: 3072 samples per PPO iteration (32 worlds gave 768, too few to see the task-ID signal
# through the variance that falls add to the returns).
num_envs: 128
save_interval: 25
rewards:
  weights:
    torque_diff: -5.0e-4
ppo:
  critic_hidden_dims: [256, 128, 64]
  # A wider logit noise and a looser trust region: with a 719-input gate, Adam's smallest useful steps
  # already move the logits by ~0.05, which at std 0.5 exceeds the experts' desired_kl of 0.01 and pins
  # the adaptive learning rate at its floor.
  init_noise_std: 1.0
  desired_kl: 0.05
  num_learning_epochs: 3
