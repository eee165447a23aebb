"""The learned first push against the lookahead's, pile by pile (studies/push_gap/README.md).

    python -m studies.push_gap EVAL_DIR:LABEL [EVAL_DIR:LABEL ...]   (each folder holds learned/lookahead/random__LABEL.jsonl)
"""

import shlex
import sys
from pathlib import Path

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from studies.push_gap.study import report

    splits = [(Path(arg.rsplit(":", 1)[0]), arg.rsplit(":", 1)[1]) for arg in sys.argv[1:]]
    print(report(splits, shlex.join(["python", "-m", "studies.push_gap", *sys.argv[1:]])), end="")
