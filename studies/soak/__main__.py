"""Soak run: consecutive training transitions, then evaluation episodes, with resident memory sampled.

    python -m studies.soak                                  # 200 transitions + 50 episodes (~35 min on 2 cores)
    python -m studies.soak --transitions 10 --episodes 2    # a quick look
    python -m studies.soak --report-only                    # the report again from studies/soak/parts.json

Each part runs the real entry point in a child process (scripts/train.py, scripts/evaluate.py); the child's
memory is sampled from /proc and written to <out_dir>/report.md, memory.csv and memory.png
(studies/soak/study.py).
"""

import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from studies.soak.study import SoakConfig, run_soak

    report = run_soak(parse_cli(SoakConfig, description=__doc__), "python -m studies.soak " + " ".join(sys.argv[1:]))
    print(report.read_text())
