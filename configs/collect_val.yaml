# The validation push data: occluded start states (target below 50 % visible), 16 pushes each, one decision
# point per pile. It chooses the push learner's model (aer/learning/pretrain.py) and never trains it.
# Differences from CollectConfig's defaults (aer/pushdata/collect.py) only.
# python scripts/collect_pushes.py --config configs/collect_val.yaml  (resumable: run it again to continue)
name: collect_val
out_dir: data/push_data_val
first_seed: 330000  # aer.seeds.PUSH_VALIDATION_FIRST
piles: 100
decisions_per_pile: 1
pushes_per_decision: 16
episode:
  task:
    target_visibility_range: [0.01, 0.5]
