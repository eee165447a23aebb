"""The push a policy picks from each validation start state, tried there, beside the random pushes recorded there.

    python scripts/policy_push.py --model runs/pretrain__0__<time>/model.pt --out results/learned/validation_pushes
    python scripts/policy_push.py --policy heuristic --out results/learned/validation_pushes_heuristic

Needs data/push_data_val (python scripts/collect_pushes.py --config configs/collect_val.yaml). Writes
<out>.json and <out>.md. What is measured: aer/evaluation/policy_push.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.evaluation.policy_push import PolicyPushConfig, run, write_report

    config = parse_cli(PolicyPushConfig, description=__doc__)
    print(write_report(config, run(config), shlex.join(["python", "scripts/policy_push.py", *sys.argv[1:]])))
