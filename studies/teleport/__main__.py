"""Can the branching collector skip the arm's moves through free space? The same pushes as the env's push,
teleported, and with another planner seed, from exact restores of the same saved states.

    python -m studies.teleport                            # 12 YCB piles x 8 pushes, about 6 minutes
    python -m studies.teleport --piles 1 --pushes 2 --out /tmp/teleport.md

Writes studies/teleport/report.md (and .json). What is measured: studies/teleport/study.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from studies.teleport.study import TeleportCheckConfig, run

    run(parse_cli(TeleportCheckConfig, description=__doc__), command=shlex.join(["python", "-m", "studies.teleport", *sys.argv[1:]]))
