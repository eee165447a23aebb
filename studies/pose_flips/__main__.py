"""studies/pose_flips/report.md: how often the target's pose estimate is turned the wrong way, on
the first frame of the place-chain piles (validation seeds 300200-300299: manifest.json),
for each number of refined PCA hypotheses (PoseEstimationConfig.candidates).

    python -m studies.pose_flips                       # 100 piles, candidates 12 and 24
    python -m studies.pose_flips --piles 20 --candidates 3 12 24

What is measured: studies/pose_flips/study.py.
"""

import argparse
import shlex
import sys
from pathlib import Path

from aer.preflight import require_repo_root

OUT = Path("studies/pose_flips/report.md")

if __name__ == "__main__":
    require_repo_root()
    from aer.preflight import preflight
    from aer.rundir import code_version
    from studies import manifest
    from studies.pose_flips.study import candidate_settings, measure, write_report

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--piles", type=int, default=100, help="piles from seed 300200 on (at most 100)")
    parser.add_argument("--candidates", type=int, nargs="+", default=[12, 24], help="settings of PoseEstimationConfig.candidates, 1-24")
    args = parser.parse_args()
    if not 1 <= args.piles <= 100:
        raise SystemExit(f"error: --piles must be in [1, 100] (the place-chain range has 100 piles), got {args.piles}")
    settings = candidate_settings(args.candidates)  # range-checked by PoseEstimationConfig
    preflight("ycb")
    first = manifest("pose_flips")["first_seed"]
    rows = measure(range(first, first + args.piles), settings)
    print(write_report(rows, list(settings), shlex.join(["python", "-m", "studies.pose_flips", *sys.argv[1:]]), code_version(), OUT))
