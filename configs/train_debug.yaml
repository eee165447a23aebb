# A few transitions on the proxy objects: the smoke and resume tests run this. Differences from
# TrainConfig's defaults (aer/learning/train_config.py) only.
name: train_debug
total_transitions: 4
learning_starts: 1
updates_per_transition: 1
batch_size: 2
target_update_interval: 2
buffer_size: 64
checkpoint_every_episodes: 1
qmap_every: 2
validate_every: 4
validation_seeds: [300000]
wandb: false
network: {width: 8, groups: 4}
exploration: {anneal_transitions: 4}
episode:
  task:
    num_objects: 5
    asset_set: proxy
    target_visibility_range: [0.01, 1.0]
  max_pushes: 2
  max_unplannable_pushes: 2
