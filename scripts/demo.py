"""Build a clutter scene, pick the target and place it in its goal pose; write a video (``make demo``).

    python scripts/demo.py                         # the embedded default
    python scripts/demo.py --config configs/demo.yaml --seed 3
"""

import logging

from aer.config import parse_cli
from aer.demo import DemoConfig, run_demo

if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    config = parse_cli(DemoConfig, description=__doc__)
    run_dir = run_demo(config)
    print(f"demo written to {run_dir}/ (episode.mp4, top_rgb.png, overview.png, summary.json)")
