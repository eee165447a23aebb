"""One whole episode with the trained push FCN: push, grasp, reorient, place; write a video (``make demo``).

    python scripts/demo.py                                        # results/learned/model.pt on validation pile occluded_val_08
    python scripts/demo.py --seed 3 --method heuristic
    python scripts/demo.py --scene-file tasks/scenes/challenging/challenging_01_seed100002.json
"""

import logging

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import ConfigError, parse_cli
    from aer.evaluation.demo import DemoConfig, run_demo

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    config = parse_cli(DemoConfig, description=__doc__)
    try:
        run_dir = run_demo(config)
    except ConfigError as err:  # a scene file or model that does not load, refused before any work
        raise SystemExit(f"error: {err}") from None
    print(f"demo written to {run_dir}/ (episode.mp4, frames.png, summary.json)")
