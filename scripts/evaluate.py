"""Evaluate a method on a scene set; one JSONL line per episode, resumable.

    python scripts/evaluate.py --method none --scenes random --episodes 100 --workers 2
    python scripts/evaluate.py --method heuristic --scenes challenging
    python scripts/evaluate.py --method random --scenes path/to/scene_folder --out-dir runs/eval
    python scripts/evaluate.py --method random --scenes occluded --backend.kind ray --backend.address <head>:6379

Rerunning the same command after an interruption runs only the episodes not yet in the JSONL. Scene files
and the model are checked before the first episode: a broken one stops the run, naming the file.
"""

from aer.preflight import preflight, require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import ConfigError, parse_cli
    from aer.evaluation.runner import EvalConfig, evaluate

    config = parse_cli(EvalConfig, description=__doc__)
    preflight(asset_set=config.episode.task.asset_set)
    try:
        print(f"records in {evaluate(config)}")
    except ConfigError as err:  # a bad scene file or model, refused before the first episode
        raise SystemExit(f"error: {err}") from None
