"""What one exact branch costs on one core at this checkout against a baseline commit's worktree, on the
same benchmark piles in the same run, and whether every label is unchanged.

    git worktree add ../wt_560c8f5 560c8f5 && ln -s tasks ../wt_560c8f5/aer_tasks
    python -m studies.branch_cost --baseline ../wt_560c8f5          # 4 piles, about 15 minutes

Writes studies/branch_cost/report.md (and .json). What is measured: studies/branch_cost/study.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from studies.branch_cost.study import BranchCostConfig, run

    run(parse_cli(BranchCostConfig, description=__doc__), command=shlex.join(["python", "-m", "studies.branch_cost", *sys.argv[1:]]))
