"""How a model ranks the pushes of the ceiling's held-out states (never trained on or chosen with).

    python scripts/heldout_ranking.py --model results/learned/model.pt --out results/learned/heldout_ranking

Writes <out>.json and <out>.md. What is measured: aer/evaluation/heldout_ranking.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.evaluation.heldout_ranking import HeldoutConfig, rank_states, write_report

    config = parse_cli(HeldoutConfig, description=__doc__)
    print(write_report(config, rank_states(config), shlex.join(["python", "scripts/heldout_ranking.py", *sys.argv[1:]])))
