# Supervised pre-training of the push FCN on the push dataset (fields: aer/learning/pretrain.py:PretrainConfig).
# python scripts/pretrain.py --config configs/pretrain.yaml  (resumable: --resume runs/pretrain__0__<time>)
name: pretrain
seed: 0
dataset: data/push_data  # training seeds (aer.seeds.PUSH_DATA)
validation: data/push_data_val  # validation seeds: chooses the model, never trains it
cache_dir: runs/push_obs_cache
max_piles: 0
max_visibility: 0.9  # the env pushes only below explore_below_visibility
targets: all
grasp_term: curve
updates: 6000
states_per_update: 8
directions_per_state: 0
lr: 0.0003
rank_weight: 1.0
rank_margin: 0.02
rank_sharpness: 10.0
augment_rotations: true
validate_every: 500
wandb: true
network:
  directions: channels
  width: 16
  groups: 8
