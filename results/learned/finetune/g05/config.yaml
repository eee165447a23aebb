name: finetune_g05
seed: 0
first_seed: 200000
total_transitions: 400
learning_starts: 64
updates_per_transition: 1
batch_size: 8
lr: 0.0001
gamma: 0.5
target_update_interval: 100
buffer_size: 5000
priority_alpha: 0.6
priority_beta: 0.4
augment_rotations: true
checkpoint_every_episodes: 20
qmap_every: 200
validate_every: 500
validation_seeds:
- 300000
- 300001
- 300002
- 300003
- 300004
- 300005
replay_from: null
init_model: results/learned/model.pt
offline_updates: 0
offline_checkpoint_every: 500
stop_after_episodes: 0
resume: null
runs_root: /work/main/runs/finetune
wandb: true
network:
  directions: rotate
  width: 16
  groups: 8
  object_edges: false
  target_footprint: false
exploration:
  eps_start: 0.3
  eps_end: 0.1
  anneal_transitions: 200
  heuristic_fraction: 0.5
episode:
  task:
    num_objects: 12
    model_ids:
    - 003_cracker_box
    - 004_sugar_box
    - 006_mustard_bottle
    - 019_pitcher_base
    - 021_bleach_cleanser
    - 035_power_drill
    - 036_wood_block
    asset_set: ycb
    pile_half_size: 0.12
    drop_clearance: 0.03
    max_redrops: 5
    settle_max_steps: 600
    target_visibility_range:
    - 0.01
    - 0.9
    max_scene_attempts: 20
    goal_xy:
    - 0.3
    - -0.56
    goal_yaw: 0.0
    success_distance: 0.02
    success_angle_deg: 15.0
    camera_width: 640
    camera_height: 480
    visibility_tile: 256
    suction:
      ideal: false
      max_contact_distance_m: 0.002
      max_seal_angle_deg: 20.0
      hold_stiffness: 10000.0
      hold_damping: 100.0
      hold_force_limit_n: 50.0
      hold_rot_stiffness: 50.0
      hold_rot_damping: 5.0
      hold_torque_limit_nm: 2.0
      max_slip_m: 0.01
  max_pushes: 10
  explore_below_visibility: 0.9
  done_visibility: 0.9
  change_cells: 200
  skip_solved_scenes: true
  unplannable_radius_m: 0.02
  max_unplannable_pushes: 20
  estimate_grasp_pose: false
  pose_estimation:
    method: icp
    model_point_count: 5000
    max_points: 300
    hypothesis_points: 100
    hypothesis_iterations: 3
    candidates: 24
    refine_iterations: 25
    tolerance_m: 1.0e-05
    min_points: 30
    inlier_threshold_m: 0.005
    max_rmse_m: 0.01
    twin_tolerance: 1.5
    appearance_margin: 0.005
    rival_deg: 30.0
    max_rivals: 3
  second_look:
    enabled: true
    look_xyz:
    - 0.55
    - 0.0
    - 0.4
    turns_deg:
    - 60.0
    - -60.0
    - 90.0
    - -90.0
    max_views: 3
    min_difference_m: 0.008
    check_after_lift: true
    disagreement_deg: 15.0
    disagreement_m: 0.02
    min_correction_deg: 45.0
    refit_min_points: 500
  push:
    length_m: 0.2
    height_m: 0.015
    approach_clearance_m: 0.15
    lift_m: 0.15
    moved_threshold_m: 0.005
    speed_m_s: 0.25
  perception:
    action_mask:
      cup_radius_m: 0.02
      start_clearance_m: 0.005
      free_height_m: 0.01
      near_target_m: 0.03
      path_samples: 11
      reach_stride: 8
    change_threshold_m: 0.01
    change_region: roi
    target_neighbourhood_m: 0.05
  grasp:
    ordering: ranked
    edge_margin_px: 6
    pixel_stride: 3
    max_normal_angle_deg: 60.0
    flatness_radius_px: 5
    max_plan_attempts: 8
    seal_attempts: 6
    min_spacing_m: 0.015
    approach_distance_m: 0.06
    overshoot_m: 0.02
    lift_m: 0.1
    approach_speed_m_s: 0.1
  motion:
    joint_speed_limits_rad_s:
    - 2.175
    - 2.175
    - 2.175
    - 2.175
    - 2.61
    - 2.61
    - 2.61
    joint_accel_limits_rad_s2:
    - 15.0
    - 7.5
    - 10.0
    - 12.5
    - 15.0
    - 20.0
    - 20.0
    joint_speed_scale: 1.0
    joint_accel_scale: 1.0
    carrying_accel_scale: 0.3
    rrt_time_s: 1.0
    obstacle_voxel_m: 0.01
    settle_steps: 1
    dense_check_rad: 0.02
    checked_tries: 4
    ik_joint_margin_rad: 0.15
