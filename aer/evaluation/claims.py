"""The paper's two claims, judged on our records with paired intervals, and the paper's Table 1 beside ours.

- :data:`CLAIMS`: "pushing helps in occluded clutter" (each pushing method minus ``none``) and "learned
  pushes beat random ones" (``learned`` minus ``random``), each with the measures that decide it and which
  way is better.
- :func:`verdict`: 'holds', 'not shown' or 'reversed', from a paired 95 % interval.
- :data:`PAPER`: the paper's reported numbers (the design notes), for comparison only.
- :func:`claims_section`: both as Markdown, for ``results/table1.md`` (:mod:`aer.evaluation.table`).

Every number of ours comes from the records (:func:`aer.evaluation.report.paired_rows` and
:func:`aer.evaluation.report.table1_rows`); nothing is typed in but the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass

from aer.evaluation.report import method_label, paired_rows, table1_rows
from aer.evaluation.stats import Estimate


@dataclass(frozen=True)
class Measure:
    """A paired measure of :func:`aer.evaluation.report.paired_rows` (``key``), how it reads (its difference
    times ``scale``, in ``unit``, to ``digits`` decimals), and which sign of method minus baseline is better (+1 or -1)."""

    key: str
    name: str
    scale: float
    unit: str
    better: int
    digits: int = 1


SUCCESS = Measure("success_difference", "success", 100, " pts", +1)
VISIBILITY = Measure("final_visibility_difference", "final-grasp visibility", 100, " pts", +1)
GAIN = Measure("gain_difference", "gain per push", 100, " pts", +1)
PUSHES = Measure("pushes_difference", "pushes per episode", 1, "", -1, digits=2)
TIME = Measure("time_difference", "robot time, s (both placed)", 1, " s", -1)


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims: ``methods`` minus ``baseline`` on every setting both ran, by ``measures``
    (the first decides the claim; the others say by what else it holds)."""

    text: str
    methods: tuple[str, ...]
    baseline: str
    measures: tuple[Measure, ...]


CLAIMS = (
    Claim("Pushing helps in occluded clutter", ("random", "learned"), "none", (SUCCESS, VISIBILITY)),
    Claim("Learned pushes beat random ones", ("learned",), "random", (SUCCESS, GAIN, VISIBILITY, PUSHES, TIME)),
)


def verdict(estimate: Estimate, better: int) -> str:
    """'holds' when the 95 % interval lies wholly on the better side of zero, 'reversed' when wholly on the
    other, 'not shown' when it holds zero (or there is nothing to judge)."""
    if estimate.count == 0:
        return "not shown"
    low, high = better * estimate.low, better * estimate.high
    return "holds" if min(low, high) > 0 else "reversed" if max(low, high) < 0 else "not shown"


def _cell(row: dict, measure: Measure) -> str:
    """One paired difference with its interval, count and verdict, e.g. '6.0 pts [-1.5, 13.9] (n=100, McNemar p 0.180): not shown'."""
    estimate = row[measure.key]
    if estimate.count == 0:
        return "n/a"
    p = f", McNemar p {row['mcnemar_p']:.3f}" if measure is SUCCESS else ""
    return f"{estimate.text(measure.scale, measure.unit, measure.digits)} (n={estimate.count}{p}): {verdict(estimate, measure.better)}"


def _claim_lines(claim: Claim, records: list[dict]) -> list[str]:
    """One claim's table (a row per setting and method) and the line that sums up its deciding measure."""
    rows = [row for row in paired_rows(records, claim.baseline) if row["method"] in claim.methods]
    if not rows:
        return []
    lines = ["", f"### {claim.text}", "", f"Method minus `{claim.baseline}`, paired on the same scenes, 95 % intervals.", "",
             "| Setting | Method | " + " | ".join(m.name for m in claim.measures) + " |", "|---|---|" + "---|" * len(claim.measures)]
    lines += [f"| {row['setting']} | {method_label(row['method'])} | " + " | ".join(_cell(row, m) for m in claim.measures) + " |" for row in rows]
    deciding = claim.measures[0]
    by_verdict: dict[str, list[str]] = {"holds": [], "not shown": [], "reversed": []}
    for row in rows:
        by_verdict[verdict(row[deciding.key], deciding.better)].append(f"{row['setting']} ({row['method']}, {row['scenes']} scenes)")
    lines += ["", f"By {deciding.name}: " + "; ".join(f"{v} on {', '.join(where)}" for v, where in by_verdict.items() if where) + "."]
    return lines


@dataclass(frozen=True)
class PaperNumber:
    """One number the paper reports in its Table 1: for ``setting`` and the measure with Table 1 row key
    ``row_key`` (paired key ``paired_key``), its no-push pipeline (ReorientBot) and AE-Reorient's values,
    or only their difference (``None`` where the paper gives no value)."""

    setting: str
    name: str
    row_key: str
    paired_key: str
    scale: float
    unit: str
    no_pushes: float | None = None
    learned: float | None = None
    difference: float | None = None


PAPER = (
    PaperNumber("random, 12 objects", "success", "success", "success_difference", 100, " %", 0.231, 0.307),
    PaperNumber("random, 12 objects", "final-grasp visibility", "visibility_final_grasp", "final_visibility_difference", 100, " %", 0.846, 0.887),
    PaperNumber("random, 12 objects", "robot time, s", "execution_time_s", "time_difference", 1, " s", difference=11.3),
    PaperNumber("challenging", "success", "success", "success_difference", 100, " %", 0.0, 0.167),
    PaperNumber("challenging", "final-grasp visibility", "visibility_final_grasp", "final_visibility_difference", 100, " %", difference=0.341),
)
"""The paper's reported numbers (``../shared/DESIGN.md``), shown beside ours for comparison only."""


def _paper_lines(records: list[dict]) -> list[str]:
    """The paper's Table 1 beside ours on the same measures: our ``none`` and ``learned`` rows and their
    paired difference (learned minus none)."""
    rows = {(row["setting"], row["method"]): row for row in table1_rows(records)}
    paired = {row["setting"]: row for row in paired_rows(records, "none") if row["method"] == "learned"}

    def value(x: float | None, number: PaperNumber, signed: bool = False) -> str:
        return "" if x is None else f"{x * number.scale:{'+' if signed else ''}.1f}{number.unit.replace('%', 'pts') if signed else number.unit}"

    lines = ["", "## The paper's Table 1 beside ours", "",
             "The paper's numbers as it reports them (not our runs; ReorientBot is its no-push pipeline, AE-Reorient its learned",
             "pushes) beside ours on the same measure and setting: our `none` and `learned` rows and learned minus none, paired",
             "on the same scenes (robot time: the scenes both placed).", "",
             "| Setting | Measure | Paper: ReorientBot | Paper: AE-Reorient | Paper: difference | Ours: none | Ours: learned | Ours: learned minus none, paired |",
             "|---|---|---|---|---|---|---|---|"]
    for number in PAPER:
        difference = number.difference
        if difference is None and number.no_pushes is not None and number.learned is not None:
            difference = number.learned - number.no_pushes
        none, learned, pair = rows.get((number.setting, "none")), rows.get((number.setting, "learned")), paired.get(number.setting)
        ours = [row[number.row_key].text(number.scale, number.unit) if row else "not run" for row in (none, learned)]
        paired_text = pair[number.paired_key].text(number.scale, number.unit.replace("%", "pts")) + f" (n={pair[number.paired_key].count})" if pair else "not run"
        lines.append(f"| {number.setting} | {number.name} | {value(number.no_pushes, number)} | {value(number.learned, number)} "
                     f"| {value(difference, number, signed=True)} | {ours[0]} | {ours[1]} | {paired_text} |")
    return lines


def claims_section(records: list[dict]) -> list[str]:
    """Markdown lines: the paper's two claims judged on ``records`` (one table each, :data:`CLAIMS`), then the
    paper's Table 1 beside ours (:data:`PAPER`)."""
    lines = ["", "## The paper's two claims, here", "",
             "A claim holds on a measure where the paired 95 % interval lies wholly on its side of zero, is reversed where it",
             "lies wholly on the other, and is not shown where it holds zero. Each setting is judged on its own (no",
             "correction for the several settings)."]
    for claim in CLAIMS:
        lines += _claim_lines(claim, records)
    return lines + _paper_lines(records)
