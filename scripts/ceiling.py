"""The ceiling a push choice can reach: many valid pushes from each held-out occluded start state, and
how repeatable a push's gain is. Resumable; two processes may split the seeds (different --first-seed).

    python scripts/ceiling.py                                   # 100 states x 16 pushes (+4 twins each)
    python scripts/ceiling.py --first-seed 705000 --states 50   # a second process's half
    python scripts/ceiling.py --report-only                     # the report from every records file
    python scripts/ceiling.py --workers 2                       # two states at a time on this machine
    python scripts/ceiling.py --backend.kind ray --backend.address <head>:6379   # one Ray task per state

Writes results/ceiling/states/states-<first seed>.jsonl and results/ceiling/ceiling.md (+ .png,
.json). What is measured: aer/evaluation/ceiling.py; the report: aer/evaluation/ceiling_report.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.evaluation.ceiling import CeilingConfig, measure
    from aer.evaluation.ceiling_report import write_report
    from aer.preflight import preflight
    from aer.rundir import code_version

    config = parse_cli(CeilingConfig, description=__doc__)
    if not config.report_only:
        preflight(config.episode.task.asset_set)
        measure(config)
    command = shlex.join(["python", "scripts/ceiling.py", *sys.argv[1:]])
    write_report(config.out_dir, config.out_dir.with_suffix(".md"), command, code_version())
