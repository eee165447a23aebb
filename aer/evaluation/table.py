"""Table 1 and its figures from a folder of evaluation records: ``scripts/make_table.py``'s
:class:`TableConfig` and :func:`make_table` (the rows: :mod:`aer.evaluation.report`; the plots:
:mod:`aer.evaluation.figures`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from aer.config import check
from aer.evaluation.claims import claims_section
from aer.evaluation.figures import plot_challenging_visibility, plot_grasp_vs_visibility, plot_success_within_budget
from aer.evaluation.report import BUDGET_FIGURE, budget_rows, load_records, paired_rows, setting_of, table1_rows, write_table1


@dataclass(frozen=True)
class TableConfig:
    """Which records Table 1 and the figures are made from, and where they go."""

    eval_dir: Path = Path("results/eval")
    """Folder of the evaluation's JSONL files."""
    out_dir: Path = Path("results")
    """Where the table and the figures are written."""
    figures: bool = True
    """Also draw the figures (off for record sets without challenging scenes, such as validation's)."""

    def __post_init__(self):
        check(Path(self.eval_dir).is_dir(), "eval_dir", f"no folder {self.eval_dir}: run scripts/evaluate.py first")


def make_table(config: TableConfig, command: str) -> tuple[int, list[str]]:
    """Write ``table1.md``, ``table1.csv`` and (with ``figures``) the three figures into ``out_dir`` from the
    records in ``eval_dir``; ``command``: the command line, quoted in the table. Returns the number of
    records and the names of the files written."""
    records = load_records(config.eval_dir)
    check(len(records) > 0, "eval_dir", f"no records in {config.eval_dir}/*.jsonl: run scripts/evaluate.py first")
    config.out_dir.mkdir(parents=True, exist_ok=True)
    budgets = budget_rows(records)
    write_table1(table1_rows(records), config.out_dir / "table1.md", config.out_dir / "table1.csv", command, paired_rows(records), config.eval_dir,
                 budgets, claims_section(records))
    written = ["table1.md", "table1.csv"]
    if config.figures:
        wide = "challenging30" if any(setting_of(r) == "challenging30" for r in records) else "challenging"
        plot_challenging_visibility(records, config.out_dir / "fig7_challenging_visibility.png", wide)
        plot_grasp_vs_visibility(records, config.out_dir / "fig1_grasp_vs_visibility.png")
        plot_success_within_budget(budgets, config.out_dir / BUDGET_FIGURE)
        written += ["fig7_challenging_visibility.png", "fig1_grasp_vs_visibility.png", BUDGET_FIGURE]
    return len(records), written
