"""Table 1 and the figures from the evaluation records.

    python scripts/make_table.py                       # reads results/eval/*.jsonl, writes into results/

Writes table1.md and table1.csv (Setting x Method: success, final grasp visibility, execution time,
with 95 % intervals and episode counts; the Markdown also pairs each method with random on the same
scenes), fig7_challenging_visibility.png (visibility per challenging scene and method) and
fig1_grasp_vs_visibility.png (grasp success against visibility, 6 and 12 objects).
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.evaluation.table import TableConfig, make_table

    config = parse_cli(TableConfig, description=__doc__)
    count, written = make_table(config, shlex.join(["python", "scripts/make_table.py", *sys.argv[1:]]))  # as typed
    print(f"{count} records -> {config.out_dir}/" + ", ".join(written))
