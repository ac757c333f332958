config:
  robot: g1_23dof
  num_envs: 256
  iterations: 400
  seed: 0
  device: cpu
  sim_backend: cpu
  save_interval: 10
  torch_threads: 1
  init_from: rpgkit/assets/stand.pt
  init_from_skills: null
  feedforward_init: upper
  env:
    gains: pbhc
    default_pose: pbhc
    self_collision: true
    sim_dt: 0.005
    decimation: 4
    num_threads: 1
    tilt_limit: 0.75
    height_limit: 0.3
    fall_height: 0.35
    body_dist_start: 1.5
    body_dist_min: 0.3
    body_dist_degree: 2.5e-05
    curriculum_up_len: 42.0
    curriculum_down_len: 40.0
    action_clip: 100.0
    residual_actions: false
    push: true
    penalty_curriculum: true
    penalty_scale_start: 0.5
    penalty_degree: 0.0001
    ground_reference: true
    termination: relative
    anchor_body: torso_link
    end_effectors:
    - left_ankle_roll_link
    - right_ankle_roll_link
    - left_hand_link
    - right_hand_link
    anchor_height_limit: 0.25
    anchor_ori_limit: 0.8
    end_effector_height_limit: 0.25
    point_dist_limit: 0.35
    reset_joint_noise: 0.05
    reset_root_vel_noise: 0.1
  rpg:
    enabled: true
    p_trans: 0.005
    p_jump: 0.01
    max_jump: 5
    target_sampling: adaptive
    target_uniform_share: 0.3
    target_ema: 0.002
    target_floor: 0.02
    switch_grace: 0.5
    switch_timing: uniform
    switch_timing_bin_s: 0.5
    switch_timing_max_scale: 4.0
    hold_target: false
  sampling:
    mode: adaptive
    bin_s: 1.0
    uniform_share: 0.2
    ema: 0.002
    kernel:
    - 1.0
    - 0.5
    - 0.25
    floor: 0.001
  obs:
    joint_vel_scale: 0.05
    ang_vel_scale: 0.25
    lin_vel_scale: 2.0
    noise_joint_pos: 0.01
    noise_joint_vel: 1.0
    noise_ang_vel: 0.3
    noise_gravity: 0.05
    noise_scale: 1.0
  rewards:
    weights:
      joint_pos: 1.0
      joint_vel: 1.0
      body_pos: 2.0
      body_rot: 0.5
      body_vel: 0.5
      body_ang_vel: 0.5
      upper_body_pos: 4.0
      feet_pos: 1.0
      max_joint_pos: 1.0
      joint_pos_limits: -10.0
      joint_vel_limits: -5.0
      torque_limits: -5.0
      feet_contact_forces: -0.01
      feet_air_time: 1.0
      feet_slip: -3.0
      torque: -1.0e-06
      torque_diff: 0.0
      collision: -30.0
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
  domain_rand:
    enabled: true
    link_mass_scale:
    - 0.9
    - 1.1
    base_com_offset:
    - 0.05
    - 0.05
    - 0.01
    friction:
    - 0.2
    - 1.2
    kp_scale:
    - 0.9
    - 1.1
    kd_scale:
    - 0.9
    - 1.1
    ctrl_delay_substeps:
    - 0
    - 4
    push_interval_s:
    - 1.0
    - 3.0
    push_max_lin_vel: 0.3
  ppo:
    actor_hidden_dims:
    - 256
    - 128
    - 64
    critic_hidden_dims:
    - 256
    - 128
    - 64
    activation: elu
    init_noise_std: 0.3
    obs_normalization: true
    num_steps_per_env: 96
    num_learning_epochs: 5
    num_mini_batches: 4
    clip_param: 0.2
    gamma: 0.99
    lam: 0.95
    value_loss_coef: 1.0
    entropy_coef: 0.0
    learning_rate: 0.0003
    max_grad_norm: 1.0
    schedule: adaptive
    desired_kl: 0.01
    critic_learning_rate: 0.001
    overlap: true
    overlap_ratio: start
    fused_adam: true
    mixed_precision: false
skills:
- jump
- punch
- sword
- kick
motions: ../../datasets/manifests/rpg_fight_clean.yaml
git_revision: 2abcd8d
