# The evaluation: EvalConfig's defaults (aer/evaluation/runner.py: Table 1's 100 random 12-object piles, no
# pushes), which this preset names and does not change. A preset states only what differs from the
# defaults; `python scripts/evaluate.py --help` lists every field.
# E.g. python scripts/evaluate.py --config configs/eval.yaml --method heuristic
{}
