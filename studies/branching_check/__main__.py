"""Does a restored state behave like the saved one? The same push repeated from one saved state inside one
process, per restore method (set_state_dict alone, a fresh PhysX scene, a rebuild), and each restore's cost.

    python -m studies.branching_check                          # 3 YCB piles x 2 pushes x 3 repeats, a few minutes
    python -m studies.branching_check --piles 1 --pushes 1 --out /tmp/branching.md

Writes studies/branching_check/report.md. What is measured: studies/branching_check/study.py; the restores:
aer/episode/branching.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from studies.branching_check.study import BranchingCheckConfig, run

    run(parse_cli(BranchingCheckConfig, description=__doc__), command=shlex.join(["python", "-m", "studies.branching_check", *sys.argv[1:]]))
