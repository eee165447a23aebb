"""Collect the branching push dataset: many pushes tried from each saved state of training piles, every
object's outcome recorded (states and outcomes, no images). Resumable: run it again to continue.

    python scripts/collect_pushes.py                           # configs/collect.yaml: 750 piles, 2 workers
    python scripts/collect_pushes.py --piles 4 --out-dir /tmp/push_data
    python scripts/collect_pushes.py --backend.kind ray --backend.address <head>:6379   # on a Ray cluster (README: Scaling out)
    python scripts/collect_pushes.py --model results/learned/model.pt --out-dir data/push_data_on_policy   # DAgger's states

Writes data/push_data/piles/<seed>.npz and data/push_data/manifest.json. What is collected:
aer/pushdata/collect.py; the format: aer/pushdata/store.py; loading and relabelling: aer/pushdata/dataset.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.learning.on_policy import collect_on_policy
    from aer.preflight import preflight
    from aer.pushdata.collect import CollectConfig, collect

    config = parse_cli(CollectConfig, description=__doc__)
    preflight(config.episode.task.asset_set)
    run = collect if config.model is None else collect_on_policy  # with a model: each pile continues from its pick
    run(config, command=shlex.join(["python", "scripts/collect_pushes.py", *sys.argv[1:]]))
