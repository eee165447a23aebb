"""Table 1 and the figures from the evaluation records.

    python scripts/make_table.py                       # reads results/eval/*.jsonl, writes into results/

Writes ``table1.md`` and ``table1.csv`` (Setting x Method: success, final grasp visibility, execution time,
with 95 % intervals and episode counts; the Markdown also pairs each method with random on the same
scenes), ``fig7_challenging_visibility.png`` (visibility per challenging scene and method) and
``fig1_grasp_vs_visibility.png`` (grasp success against visibility, 6 and 12 objects).
"""

import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

from aer.config import check, parse_cli
from aer.evaluation.report import load_records, paired_rows, plot_challenging_visibility, plot_grasp_vs_visibility, table1_rows, write_table1


@dataclass(frozen=True)
class TableConfig:
    eval_dir: Path = Path("results/eval")
    """Folder of the evaluation's JSONL files."""
    out_dir: Path = Path("results")
    """Where the table and the figures are written."""
    figures: bool = True
    """Also draw the figures (off for record sets without challenging scenes, such as validation's)."""

    def __post_init__(self):
        check(Path(self.eval_dir).is_dir(), "eval_dir", f"no folder {self.eval_dir}: run scripts/evaluate.py first")


if __name__ == "__main__":
    config = parse_cli(TableConfig, description=__doc__)
    records = load_records(config.eval_dir)
    check(len(records) > 0, "eval_dir", f"no records in {config.eval_dir}/*.jsonl: run scripts/evaluate.py first")
    config.out_dir.mkdir(parents=True, exist_ok=True)
    command = shlex.join(["python", "scripts/make_table.py", *sys.argv[1:]])  # as typed
    write_table1(table1_rows(records), config.out_dir / "table1.md", config.out_dir / "table1.csv", command, paired_rows(records), config.eval_dir)
    written = ["table1.md", "table1.csv"]
    if config.figures:
        plot_challenging_visibility(records, config.out_dir / "fig7_challenging_visibility.png")
        plot_grasp_vs_visibility(records, config.out_dir / "fig1_grasp_vs_visibility.png")
        written += ["fig7_challenging_visibility.png", "fig1_grasp_vs_visibility.png"]
    print(f"{len(records)} records -> {config.out_dir}/" + ", ".join(written))
