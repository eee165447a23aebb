# On-policy (DAgger) push data: training piles whose episode continues from the shipped push FCN's own pick,
# so each decision point after the start is a state that policy reaches; labelled as the branching push data.
# Differences from CollectConfig's defaults (aer/pushdata/collect.py) only.
# python scripts/collect_pushes.py --config configs/collect_on_policy.yaml  (resumable: run it again to continue)
name: collect_on_policy
out_dir: data/push_data_on_policy
first_seed: 610000  # aer.seeds.PUSH_ON_POLICY_FIRST
piles: 250
model: results/learned/model.pt
