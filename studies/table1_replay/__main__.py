"""Do Table 1's records still describe main? A few of its episodes replayed at today's code (study.py).

    python -m studies.table1_replay run OUT       # replay the episodes into OUT (about 8 min on one core), then compare
    python -m studies.table1_replay compare OUT   # compare OUT's records with results/eval's

Writes studies/table1_replay/report.md.
"""

import shlex
import sys
from pathlib import Path

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from studies.table1_replay.study import compare, replay, report

    command, out = sys.argv[1], Path(sys.argv[2])
    if command == "run":
        replay(out)
    text = report(compare(out), shlex.join(["python", "-m", "studies.table1_replay", *sys.argv[1:]]))
    Path("studies/table1_replay/report.md").write_text(text)
    print(text)
