"""Which preset makes the push policy decide? Success within a push budget, from one evaluation per method.

One run per method with the paper's budget (10 pushes) gives success at every smaller budget
(``aer.evaluation.report.placed_within``, the product's success-within-budget table). The split
is wanted where no pushes place under 20 %, random pushes at most 70 % and the lookahead at least 20 points
more than random (issue 37, item 5).
"""

from __future__ import annotations

import json
from pathlib import Path

from aer.evaluation.report import BUDGETS, placed_within
from aer.evaluation.stats import mcnemar_p, paired_success_interval, wilson_interval


def load(path: Path) -> dict[str, dict]:
    """Records of one JSONL file by scene file name (errors count as failures)."""
    return {Path(r["scene_file"]).name: r for r in map(json.loads, path.read_text().splitlines())}


METHODS = ("none", "random", "heuristic", "learned", "lookahead")
"""Methods reported, in this order, where their JSONL is in the folder."""


def report(eval_dir: Path, scenes_label: str, command: str) -> str:
    """Markdown: success within each budget per method (Wilson 95 %), and each pushing method paired against random."""
    runs = {m: load(p) for m in METHODS if (p := eval_dir / f"{m}__{scenes_label}.jsonl").is_file()}
    scenes = sorted(set.intersection(*(set(r) for r in runs.values())))
    lines = [f"Made by `{command}` from `{eval_dir}` ({len(scenes)} scenes every method ran).", "",
             "| method | " + " | ".join(f"within {b}" for b in BUDGETS) + " |", "|---|" + "---|" * len(BUDGETS)]
    for method, records in runs.items():
        cells = [wilson_interval(sum(placed_within(records[s], b) for s in scenes), len(scenes)).text(100, " %") for b in BUDGETS]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    for method in [m for m in runs if m not in ("none", "random")] if "random" in runs else []:
        lines += ["", f"{method.capitalize()} minus random, paired over the same scenes (Newcombe 95 %, McNemar p):", ""]
        for b in BUDGETS[1:]:
            a = [placed_within(runs[method][s], b) for s in scenes]
            r = [placed_within(runs["random"][s], b) for s in scenes]
            both, only_a = sum(x and y for x, y in zip(a, r)), sum(x and not y for x, y in zip(a, r))
            only_r, neither = sum(y and not x for x, y in zip(a, r)), sum(not x and not y for x, y in zip(a, r))
            diff = paired_success_interval(both, only_a, only_r, neither)
            lines.append(f"- within {b}: {diff.text(100, ' pts')} (only {method} {only_a}, only random {only_r}; p = {mcnemar_p(only_a, only_r):.3f})")
    return "\n".join(lines) + "\n"
