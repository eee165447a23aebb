# Offline refit (fields: aer/learning/train.py:TrainConfig): more DQN updates on a finished run's replay buffer,
# no new collection. Starts from that run's model and transitions, which the command line names:
#   python scripts/train.py --config configs/train_refit.yaml \
#       --replay_from runs/train__0__<time> --init_model runs/train__0__<time>/model.pt
# Everything else is configs/train.yaml's: the same buffer, loss, network and 6 validation scenes (a round
# after every 1000 updates). About 25 min on this 2-core machine.
name: refit
seed: 0
first_scene_seed: 200000
total_transitions: 2500
offline_updates: 3000
offline_checkpoint_every: 1000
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
  num_objects: 12
  asset_set: ycb
  max_pushes: 10
  skip_solved_scenes: true
  target_visibility_range: [0.01, 0.9]
