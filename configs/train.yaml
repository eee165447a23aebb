# DQN training of the push FCN (fields: aer/learning/train_config.py:TrainConfig, whose defaults are these values).
# About 3 h on one CPU core (resumable: --resume RUN_DIR).
name: train
seed: 0
first_seed: 200000
total_transitions: 2500
learning_starts: 64
updates_per_transition: 2
batch_size: 8
lr: 1.0e-4
gamma: 0.5
target_update_interval: 100
buffer_size: 5000
checkpoint_every_episodes: 20
qmap_every: 200
validate_every: 500
network:
  directions: channels
  width: 16
exploration:
  eps_start: 1.0
  eps_end: 0.1
  anneal_transitions: 1500
  heuristic_fraction: 0.5
episode:
  task:
    num_objects: 12
    asset_set: ycb
    target_visibility_range: [0.01, 0.9]
  max_pushes: 10
  skip_solved_scenes: true
