# The branching push dataset: CollectConfig's defaults (aer/pushdata/collect.py), which this preset names
# and does not change. A preset states only what differs from the defaults; `--help` lists every field.
# python scripts/collect_pushes.py --config configs/collect.yaml  (resumable: run it again to continue)
{}
