name: off_g0.0
seed: 0
first_scene_seed: 200000
total_transitions: 2500
learning_starts: 64
updates_per_transition: 2
batch_size: 8
lr: 0.0001
gamma: 0.0
target_update_interval: 100
buffer_size: 5000
priority_alpha: 0.6
priority_beta: 0.4
augment_rotations: true
checkpoint_every_episodes: 20
qmap_every: 200
validate_every: 0
validation_seeds:
- 300000
- 300001
- 300002
- 300003
- 300004
- 300005
replay_from: /work/run5/runs/train__0__20261215-050254
init_model: null
offline_updates: 2000
offline_checkpoint_every: 1000
stop_after_episodes: 0
resume: null
runs_root: /work/exp/runs
wandb: false
network:
  directions: channels
  width: 16
  groups: 8
exploration:
  eps_start: 1.0
  eps_end: 0.1
  anneal_transitions: 1500
  heuristic_fraction: 0.5
episode:
  num_objects: 12
  asset_set: ycb
  max_pushes: 10
  explore_below_visibility: 0.9
  done_visibility: 0.9
  change_cells: 200
  target_visibility_range:
  - 0.01
  - 0.9
  skip_solved_scenes: true
  unplannable_radius_m: 0.02
  max_unplannable_pushes: 20
  estimate_grasp_pose: false
  perception:
    action_mask:
      push:
        length_m: 0.2
        height_m: 0.015
        approach_clearance_m: 0.15
        lift_m: 0.15
        moved_threshold_m: 0.005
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
    min_spacing_m: 0.015
    approach_distance_m: 0.06
    overshoot_m: 0.02
    lift_m: 0.1
  motion:
    joint_speed_scale: 0.5
    joint_accel_scale: 0.5
    rrt_time_s: 1.0
    obstacle_voxel_m: 0.01
    settle_steps: 3
