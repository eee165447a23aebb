"""Evaluate a method on a scene set; one JSONL line per episode, resumable.

    python scripts/evaluate.py --method none --scenes random --episodes 100 --workers 2
    python scripts/evaluate.py --method heuristic --scenes challenging
    python scripts/evaluate.py --method random --scenes path/to/scene_folder --out-dir runs/eval

Rerunning the same command after an interruption runs only the episodes not yet in the JSONL.
"""

from aer.config import parse_cli
from aer.evaluation.runner import EvalConfig, evaluate
from aer.preflight import preflight

if __name__ == "__main__":
    config = parse_cli(EvalConfig, description=__doc__)
    preflight(asset_set=config.asset_set)
    print(f"records in {evaluate(config)}")
