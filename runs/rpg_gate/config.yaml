gating:
  num_envs: 128
  iterations: 1500
  seed: 0
  device: cpu
  save_interval: 25
  torch_threads: 1
  smooth_coef: 0.1
  task_reward_weight: 2.0
  ppo:
    actor_hidden_dims:
    - 256
    - 128
    critic_hidden_dims:
    - 256
    - 128
    - 64
    activation: elu
    init_noise_std: 1.0
    obs_normalization: true
    num_steps_per_env: 24
    num_learning_epochs: 3
    num_mini_batches: 4
    clip_param: 0.2
    gamma: 0.99
    lam: 0.95
    value_loss_coef: 1.0
    entropy_coef: 0.0
    learning_rate: 0.0003
    max_grad_norm: 1.0
    schedule: adaptive
    desired_kl: 0.05
    critic_learning_rate: null
    overlap: false
    overlap_ratio: behaviour
    fused_adam: true
    mixed_precision: false
  rewards:
    weights:
      joint_pos: 0.3
      joint_vel: 0.3
      body_pos: 0.6
      body_rot: 0.2
      body_vel: 0.2
      body_ang_vel: 0.1
      upper_body_pos: 0.2
      feet_pos: 0.6
      max_joint_pos: 1.0
      joint_pos_limits: -5.0
      joint_vel_limits: -3.0
      torque_limits: -4.0
      feet_contact_forces: -0.01
      feet_air_time: 1.0
      feet_slip: -2.0
      torque: -1.0e-06
      torque_diff: -0.0005
      collision: -20.0
      termination: -300.0
      alive: 0.8
    sigma0:
      joint_pos: 0.3
      joint_vel: 30.0
      body_pos: 0.015
      body_rot: 1.0
      body_vel: 1.0
      body_ang_vel: 15.0
      upper_body_pos: 0.015
      feet_pos: 0.01
      max_joint_pos: 1.0
    adaptive_sigma: true
    sigma_alpha: 0.001
    soft_joint_pos_limit: 0.95
    soft_joint_vel_limit: 0.95
    soft_torque_limit: 0.85
    max_contact_force: 400.0
    air_time_target: 0.3
    slip_force_threshold: 1.0
skills:
- jump
- punch
- sword
- kick
experts: ../rpg_p13_1100
motions: ../../datasets/manifests/rpg_fight_clean.yaml
git_revision: c6b154d-dirty
