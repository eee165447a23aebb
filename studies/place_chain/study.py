"""What the downstream chain loses (``studies/place_chain/place_chain.md``): of the targets grasped, how
many are placed within the task's 2 cm / 15 deg; of the targets that reached 90 % visibility, how many
were grasped; each with a Wilson interval, and every loss by its reason. One section per evaluation
folder (e.g. before and after a change, on the same piles), the command that made each beside it.

A failed place is named as :func:`aer.evaluation.lost_targets.place_loss` names it.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from aer.evaluation.lost_targets import place_loss
from aer.evaluation.report import load_records, scene_key
from aer.evaluation.stats import Estimate, mcnemar_p, paired_success_interval, wilson_interval
from studies import HERE, manifest

VISIBLE = 0.9
"""A target at least this visible at its final grasp attempt should be grasped (issue 19)."""
PLACED_GOAL = GRASPED_GOAL = 0.95
"""Goals: the share of grasped targets placed, and of visible targets grasped."""


REPORTS: list[dict] = manifest("place_chain")["reports"]
"""Each report's name (the report is ``studies/place_chain/<name>.md``), its piles' first seed, its records
folder and its sections, oldest first (``manifest.json``: a section is the records subfolder made at the
commit it names)."""
COMMAND: str = manifest("place_chain")["command"]
"""The command that makes a section's records, run from a checkout of its commit."""


def write_reports() -> list[str]:
    """Write every report of :data:`REPORTS` from the sections whose folders hold records; returns their texts.
    Raises SystemExit naming the commands when a report has no records at all."""
    texts = []
    for report in REPORTS:
        folder, first, names = report["records"], report["first_seed"], report["sections"]
        sections = [(name, Path(folder) / name, COMMAND.format(first=first, folder=f"{folder}/{name}")) for name in names
                    if any((Path(folder) / name).glob("*.jsonl"))]
        if not sections:
            raise SystemExit(f"error: no evaluation records under {folder}/{{{','.join(names)}}}: run {COMMAND.format(first=first, folder=folder + '/<commit>')}")
        texts.append(write_report(sections, HERE / "place_chain" / f"{report['name']}.md"))
    return texts


def chain_summary(records: list[dict]) -> dict:
    """Rates (Wilson intervals) and loss counts of one evaluation's records."""
    grasped = [r for r in records if r["grasp_success"]]
    visible = [r for r in records if r["visibility_final_grasp"] >= VISIBLE]
    return {
        "episodes": len(records),
        "placed_of_grasped": wilson_interval(sum(r["success"] for r in grasped), len(grasped)),
        "grasped_of_visible": wilson_interval(sum(r["grasp_success"] for r in visible), len(visible)),
        "place_losses": Counter(place_loss(r) for r in grasped if not r["success"]),
        "grasp_losses": Counter(r["grasp_status"] or r["end_reason"] or "no_attempt" for r in visible if not r["grasp_success"]),
        "commits": sorted({r.get("commit", "?") for r in records}),
    }


def _rate(estimate: Estimate, goal: float) -> str:
    if estimate.count == 0:
        return "n/a"
    verdict = "met" if estimate.value >= goal else "NOT met"
    return f"{round(estimate.value * estimate.count)}/{estimate.count} = {estimate.text(100, ' %')} (goal {goal:.0%}: {verdict})"


def write_report(sections: list[tuple[str, Path, str]], path: Path) -> str:
    """``sections``: (label, evaluation folder, command) each, oldest first; writes and returns the markdown,
    with the last section paired against the first and against the one before it."""
    lines = ["# The downstream chain: grasped targets placed, visible targets grasped", "",
             f"Made by `python -m studies.place_chain` from the evaluation records below. Placed: within 2 cm / 15 deg of the goal "
             f"(the task's success). Visible: at least {VISIBLE:.0%} of the target visible at its final grasp attempt. "
             "Intervals: Wilson 95 %.", ""]
    records = [load_records(folder) for _, folder, _ in sections]
    for (label, folder, command), mine in zip(sections, records):
        s = chain_summary(mine)
        lines += [f"## {label}", "", f"`{command}` ({s['episodes']} episodes, commit {', '.join(s['commits'])}; records: `{folder}`)", "",
                  f"- grasped targets placed: {_rate(s['placed_of_grasped'], PLACED_GOAL)}",
                  f"- targets >= {VISIBLE:.0%} visible that were grasped: {_rate(s['grasped_of_visible'], GRASPED_GOAL)}", "",
                  "| grasped but not placed: reason | count |", "|---|---:|",
                  *[f"| {k} | {v} |" for k, v in s["place_losses"].most_common()], "",
                  f"| >= {VISIBLE:.0%} visible but not grasped: reason | count |", "|---|---:|",
                  *[f"| {k} | {v} |" for k, v in s["grasp_losses"].most_common()], "", *_per_class(mine), *_per_verdict(mine)]
    for earlier in sorted({0, len(sections) - 2}) if len(sections) >= 2 else ():  # the last against the first and the one before it
        lines += _paired(sections[earlier][0], records[earlier], sections[-1][0], records[-1])
    text = "\n".join(lines)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text)
    return text


def _per_verdict(records: list[dict]) -> list[str]:
    """Grasped and placed targets per verdict of the grasp-time estimate (``pose_appearance``: 'none' no
    doubt or no cue, 'resolved' by colour, 'resolved_after_lift' / 'resolved_by_turn' by a second look,
    'ambiguous' undecided)."""
    verdict = lambda r: r.get("pose_appearance", "(not recorded)") or "(no estimate)"  # noqa: E731
    grasped = [r for r in records if r["grasp_success"]]
    lines = ["| grasp-time estimate | grasped | placed |", "|---|---:|---:|"]
    for name, count in Counter(verdict(r) for r in grasped).most_common():
        lines.append(f"| {name} | {count} | {sum(r['success'] for r in grasped if verdict(r) == name)} |")
    return [*lines, ""]


def _per_class(records: list[dict]) -> list[str]:
    """Grasped and placed targets per target class (records that name their target's class only)."""
    named = [r for r in records if "target_model" in r]
    if not named:
        return []
    lines = ["| target class | episodes | grasped | placed of grasped |", "|---|---:|---:|---:|"]
    for model_id in sorted({r["target_model"] for r in named}):
        mine = [r for r in named if r["target_model"] == model_id]
        grasped = [r for r in mine if r["grasp_success"]]
        lines.append(f"| {model_id} | {len(mine)} | {len(grasped)} | {sum(r['success'] for r in grasped)}/{len(grasped)} |")
    return [*lines, ""]


def _paired(first: str, before: list[dict], last: str, after: list[dict]) -> list[str]:
    """Episode success on the piles both sections ran: the difference (Newcombe's paired interval, points),
    McNemar's exact p and the piles only one of them placed."""
    a, b = {scene_key(r): r for r in before}, {scene_key(r): r for r in after}
    common = [k for k in a if k in b]
    only_last = sum(b[k]["success"] and not a[k]["success"] for k in common)
    only_first = sum(a[k]["success"] and not b[k]["success"] for k in common)
    both = sum(a[k]["success"] and b[k]["success"] for k in common)
    difference = paired_success_interval(both, only_last, only_first, len(common) - both - only_last - only_first)
    return [f"## {last} vs {first}, paired on the same piles", "",
            f"- episode success: {first} {both + only_first}/{len(common)}, {last} {both + only_last}/{len(common)}; "
            f"difference {difference.text(100, ' pts')} (Newcombe's paired interval, 95 %; McNemar exact p = {mcnemar_p(only_last, only_first):.3f}) "
            f"over {len(common)} piles",
            f"- placed only {last}: {only_last} piles; only {first}: {only_first}", ""]
