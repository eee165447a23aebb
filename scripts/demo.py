"""Build a clutter scene and write what the top camera sees (``make demo``).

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
    print(f"demo written to {run_dir}/ (top_rgb.png, overview.png, summary.json)")
