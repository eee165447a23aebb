"""Table 1 and the figures, from the evaluation's JSONL records (``aer.evaluation.runner``).

Every number here is computed from the records; nothing is typed in. The paper's own numbers are in
:mod:`aer.evaluation.claims`, beside ours in a labelled section of their own.

- :func:`table1_rows`: one row per (setting, method) with the paper's columns: pick-and-place success rate
  (Wilson 95 % interval), target visibility at the final grasp (mean, t 95 % interval), robot execution
  time over successful episodes (mean, t 95 % interval), plus the mean visibility gain per push over
  episodes that pushed, and the episode counts.
- :func:`paired_rows`: each method against a baseline on the scenes both ran (same seed or scene file):
  the success difference (Newcombe's paired interval, McNemar's test) and the other measures' paired
  t 95 % intervals (:mod:`aer.evaluation.stats`), which remove the scene-to-scene spread the unpaired
  intervals carry.
- :func:`budget_rows`: success within a push budget (0, 1, 2, 3, 5, 10 pushes) per (setting, method),
  from the same records (:func:`placed_within`).
- :func:`write_table1`: the table's Markdown and CSV. :mod:`aer.evaluation.table` makes them and the
  figures (:mod:`aer.evaluation.figures`) from a folder of records (``scripts/make_table.py``).

A setting is read from each record (``scenes`` and ``num_objects``), so file names carry no meaning.
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

from aer.evaluation.lost_targets import place_loss
from aer.evaluation.stats import mcnemar_p, mean_interval, paired_success_interval, wilson_interval

METHOD_ORDER = ("none", "random", "heuristic", "learned", "lookahead")
BUDGET_FIGURE = "fig_success_within_budget.png"
"""The success-within-budget figure's file name, beside the table."""


def load_records(eval_dir: Path) -> list[dict]:
    """All records of every ``*.jsonl`` under ``eval_dir`` (a torn last line from a kill is skipped)."""
    records = []
    for path in sorted(Path(eval_dir).glob("*.jsonl")):
        for line in path.read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return records


def setting_of(record: dict) -> str:
    """'random, 12 objects', 'challenging', or the scene folder's name."""
    scenes = record.get("scenes", "random")
    return f"random, {record.get('num_objects', 12)} objects" if scenes == "random" else scenes


def gain_per_push(record: dict) -> float:
    """Visibility gain from the start to the final grasp, per push (records with pushes > 0)."""
    return (record["visibility_final_grasp"] - record["visibility_start"]) / record["pushes"]


PAPER_PUSH_BUDGET = 10
"""The paper's pushes per episode (``EpisodeConfig.max_pushes``' default)."""
BUDGETS = (0, 1, 2, 3, 5, 10)
"""Push budgets of the success-within-budget table and figure (0: the grasp before any push)."""


STALL_GAIN = 0.01
"""A push that raises the target's visibility by less than this (a fraction: 1 point) gains little."""
STALL_LIMIT = 3
"""Issue 37's bar: no episode spends more than this many pushes in a row that each gain little."""


def longest_stall(record: dict) -> int:
    """The most executed pushes in a row of the episode that each gained less than :data:`STALL_GAIN` (its
    ``push_gains``, fractions, one per executed push)."""
    run = longest = 0
    for gain in record["push_gains"]:
        run = run + 1 if gain < STALL_GAIN else 0
        longest = max(longest, run)
    return longest


def placed_within(record: dict, budget: int) -> bool:
    """Whether the episode placed its target with at most ``budget`` executed pushes. An episode run with the
    paper's budget (10) is, up to its k-th push, the episode a budget of k would run (the same scene and draws,
    the grasp tried after every push), so it succeeds under budget k exactly when it did within k pushes."""
    return bool(record.get("success")) and record.get("pushes", 0) <= budget


def budget_rows(records: list[dict]) -> list[dict]:
    """One dict per (setting, method), in :func:`table1_rows`' order: ``within`` {budget: Wilson estimate of
    success within that many pushes, over all the row's episodes (errors count as failures)}, for the budgets
    up to the smallest of its episodes' own (``max_pushes``; the paper's 10 for records made before the
    field): what an episode would have done with more pushes than it had is not in its record."""
    rows = []
    for (setting, method), group in _grouped(records).items():
        own = min(r.get("max_pushes", PAPER_PUSH_BUDGET) for r in group)
        rows.append({"setting": setting, "method": method,
                     "within": {b: wilson_interval(sum(placed_within(r, b) for r in group), len(group)) for b in BUDGETS if b <= own}})
    return rows


def table1_rows(records: list[dict]) -> list[dict]:
    """One dict per (setting, method) present, settings in first-seen order, methods in :data:`METHOD_ORDER`."""
    rows = []
    for (setting, method), group in _grouped(records).items():
        ran = [r for r in group if "error" not in r]  # errored episodes count as failures, have no measures
        pushed = [r for r in ran if r["pushes"] > 0]
        rows.append({
            "setting": setting,
            "method": method,
            "episodes": len(group),
            "success": wilson_interval(sum(r["success"] for r in group), len(group)),
            "grasp_success": wilson_interval(sum(r["grasp_success"] for r in group), len(group)),
            "errors": len(group) - len(ran),
            "visibility_final_grasp": mean_interval(r["visibility_final_grasp"] for r in ran),
            "execution_time_s": mean_interval(r["sim_time_s"] for r in ran if r["success"]),
            "pushes": mean_interval(r["pushes"] for r in ran),
            "refused_pushes": mean_interval(r["unplannable_pushes"] for r in ran if "unplannable_pushes" in r),
            "gain_per_push": mean_interval(gain_per_push(r) for r in pushed),
            "not_grasped": sum(not r["grasp_success"] for r in ran),
            "place_losses": Counter(place_loss(r) for r in ran if r["grasp_success"] and not r["success"]),
            "placed_of_grasped": wilson_interval(sum(r["success"] for r in ran), sum(r["grasp_success"] for r in ran)),
            "commits": _commit_counts(group),
            "refusal_rules": refusal_rules(group),
            "stalls": [longest_stall(r) for r in ran if "push_gains" in r],
        })
    return rows


def _grouped(records: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """The records per (setting, method), keys in table order: settings first-seen, methods in
    :data:`METHOD_ORDER`."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for record in records:
        groups.setdefault((setting_of(record), record["method"]), []).append(record)
    settings = list(dict.fromkeys(setting for setting, _ in groups))
    return {key: groups[key] for key in sorted(groups, key=lambda k: (settings.index(k[0]), method_rank(k[1])))}


def scene_key(record: dict) -> str:
    """The scene an episode ran: its scene file's stem for saved scenes, else its seed."""
    return Path(record["scene_file"]).stem if record.get("scene_file") else f"seed {record['seed']}"


PAIRED_MEASURES = {
    "gain_difference": ("gain per push", lambda r: gain_per_push(r), lambda r: r["pushes"] > 0),
    "final_visibility_difference": ("final-grasp visibility", lambda r: r["visibility_final_grasp"], lambda r: True),
    "pushes_difference": ("pushes per episode", lambda r: r["pushes"], lambda r: True),
    "refused_difference": ("refused pushes", lambda r: r.get("unplannable_pushes", 0), lambda r: "unplannable_pushes" in r),
    "time_difference": ("execution time, s", lambda r: r["sim_time_s"], lambda r: r["success"]),
}
"""Paired measures: (name, value of a record, whether a record counts), each over the scenes where both
records count (gain per push: both pushed; execution time: both placed the target, as in Table 1)."""


def paired_rows(records: list[dict], baseline: str = "random") -> list[dict]:
    """One dict per (setting, method other than ``baseline``) on the scenes that both ran without error:
    ``scenes`` (count), ``unpaired`` (scenes only one of the two ran, left out), ``only_method`` /
    ``only_baseline`` (scenes that only one of the two placed), ``success_difference`` (method minus
    baseline, a fraction, Newcombe's interval: :func:`paired_success_interval`), ``mcnemar_p`` (exact), and one paired
    Student-t difference (method minus baseline) per :data:`PAIRED_MEASURES` key. Settings and methods in
    :func:`table1_rows`' order."""
    by_scene = {key: {scene_key(r): r for r in group} for key, group in _grouped([r for r in records if "error" not in r]).items()}
    rows = []
    for (setting, method), mine in by_scene.items():
        base = by_scene.get((setting, baseline))
        if method == baseline or base is None:
            continue
        common = [key for key in mine if key in base]
        only_method = sum(mine[k]["success"] and not base[k]["success"] for k in common)
        only_baseline = sum(base[k]["success"] and not mine[k]["success"] for k in common)
        both = sum(mine[k]["success"] and base[k]["success"] for k in common)
        row = {
            "setting": setting, "method": method, "scenes": len(common), "unpaired": len(set(mine) ^ set(base)),
            "only_method": only_method, "only_baseline": only_baseline,
            "success_difference": paired_success_interval(both, only_method, only_baseline, len(common) - both - only_method - only_baseline),
            "mcnemar_p": mcnemar_p(only_method, only_baseline),
        }
        for key, (_, value, counts) in PAIRED_MEASURES.items():
            row[key] = mean_interval(value(mine[k]) - value(base[k]) for k in common if counts(mine[k]) and counts(base[k]))
        rows.append(row)
    return rows


def _commit_counts(records: list[dict]) -> dict[str, int]:
    """Episodes per code version: the record's ``commit``, 'not recorded' for records older than that field."""
    return dict(Counter(record.get("commit", "not recorded") for record in records))


def refusal_rules(records: list[dict]) -> dict[str, str]:
    """What each code version did with a push the planner found no plan for, from the fields its records
    carry (the oldest records carry none and are left out): {commit: rule}."""
    rules = {}
    for record in records:
        if "unplannable_pushes" in record:
            rules[record.get("commit", "not recorded")] = (
                f"refused: not executed, not counted as a push, masked out within {100 * record['unplannable_radius_m']:g} cm, "
                f"at most {record['max_unplannable_pushes']} per episode")
        elif record.get("unplannable_radius_m"):
            rules[record.get("commit", "not recorded")] = (
                f"counted as a push; pushes within {100 * record['unplannable_radius_m']:g} cm of it masked out")
    return rules


def _loss_lines(rows: list[dict]) -> list[str]:
    """The section on where each row lost its targets: before the grasp, or after it and why."""
    lines = ["", "## Where the targets were lost", "",
             "Of each row's episodes (errors left out): those that ended without the target held, and those that held it",
             "and did not place it, by the place's reason (`aer.evaluation.lost_targets.place_loss`); placed of grasped with its",
             "Wilson 95 % interval. A push policy changes what reaches the grasp; what is lost after it is the downstream",
             "chain's (issue 19).", "",
             "| Setting | Method | Not grasped | Grasped, not placed | Placed of grasped | Losses after the grasp |", "|---|---|---|---|---|---|"]
    for row in rows:
        losses = ", ".join(f"{reason} {n}" for reason, n in row["place_losses"].most_common()) or "none"
        lines.append(f"| {row['setting']} | {method_label(row['method'])} | {row['not_grasped']} | {sum(row['place_losses'].values())} "
                     f"| {row['placed_of_grasped'].rate_text()} | {losses} |")
    return lines


def _stall_lines(rows: list[dict]) -> list[str]:
    """The section on pushes that gain little: per row, the episodes with more than :data:`STALL_LIMIT` of them in a
    row, and the longest such run (over the records that carry each push's gain)."""
    counted = [row for row in rows if row["stalls"]]
    if not counted:
        return []
    lines = ["", "## Pushes that gain little", "",
             f"Of each row's episodes whose records give every push's gain: those with more than {STALL_LIMIT} pushes in a row that",
             f"each raised the target's visibility by less than {100 * STALL_GAIN:.0f} point, and the longest such run in the row.", "",
             f"| Setting | Method | Episodes | More than {STALL_LIMIT} in a row | Longest run |", "|---|---|---|---|---|"]
    for row in counted:
        stuck = sum(n > STALL_LIMIT for n in row["stalls"])
        lines.append(f"| {row['setting']} | {method_label(row['method'])} | {len(row['stalls'])} | {stuck} | {max(row['stalls'])} |")
    return lines


def _budget_lines(budgets: list[dict], figure: str) -> list[str]:
    """The success-within-budget section: each row's success within 0, 1, 2, 3, 5 and 10 pushes."""
    if not budgets:
        return []
    lines = ["", "## Success within a push budget", "",
             "Each row's episodes that placed the target with at most k pushes, of all its episodes (Wilson 95 %), from the",
             f"same records: an episode is, up to its k-th push, the episode a budget of k would run. Plot: `{figure}`.", "",
             "| Setting | Method | " + " | ".join(f"within {b}" for b in BUDGETS) + " |", "|---|---|" + "---|" * len(BUDGETS)]
    for row in budgets:
        cells = [row["within"][b].text(100, " %", 0) if b in row["within"] else "beyond its budget" for b in BUDGETS]
        lines.append(f"| {row['setting']} | {method_label(row['method'])} | " + " | ".join(cells) + " |")
    return lines


def _commit_headline(rows: list[dict]) -> str:
    """The commit most episodes name and the rows that did not run there alone ('Every row ran at `c`.'),
    for the table's header and its code-versions section; '' when there are no records."""
    totals = Counter()
    for row in rows:
        totals.update(row["commits"])
    named = [commit for commit, _ in totals.most_common() if commit != "not recorded"]
    if not named:
        return "No record names its commit." if totals else ""
    mixed = [f"{row['setting']} / {row['method']}" for row in rows if set(row["commits"]) != {named[0]}]
    return f"Every row ran at `{named[0]}`" + (f" except: {'; '.join(mixed)}." if mixed else ".")


def _commit_lines(rows: list[dict]) -> list[str]:
    """The code-versions section: :func:`_commit_headline`, each row's episodes per commit, and each
    commit's rule for pushes with no plan."""
    headline = _commit_headline(rows)
    if not headline:
        return []
    rules = {}
    for row in rows:
        rules.update(row["refusal_rules"])
    lines = ["", "## Code versions behind the records", "", headline, "", "| Setting | Method | Episodes per commit |", "|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['setting']} | {row['method']} | " + ", ".join(f"{c}: {n}" for c, n in sorted(row["commits"].items())) + " |")
    if rules:
        lines += ["", "A push the planner found no plan for, by commit:", ""]
        lines += [f"- `{commit}`: {rule}" for commit, rule in sorted(rules.items())]
    return lines


def method_label(method: str) -> str:
    """A method's name in the tables; a privileged one (the simulator as a model) says so."""
    from aer.evaluation.runner import PRIVILEGED

    return f"{method} (privileged: simulator lookahead)" if method in PRIVILEGED else method


def method_rank(method: str) -> int:
    """A method's place in the tables: :data:`METHOD_ORDER`, then any other."""
    return METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER)


def write_table1(rows: list[dict], md_path: Path, csv_path: Path, command: str, paired: list[dict] = (),
                 eval_dir: Path = Path("results/eval"), budgets: list[dict] = (), claims: list[str] = ()) -> None:
    """Write the table as Markdown (with the command that made it from the records in ``eval_dir``, the
    ``paired`` rows of :func:`paired_rows` and the ``budgets`` rows of :func:`budget_rows` in sections of
    their own, and last the ``claims`` lines of :func:`aer.evaluation.claims.claims_section`) and as CSV
    (values and bounds)."""
    lines = [
        "# Table 1: pick-and-place in clutter",
        "",
        f"Made by `{command}` from the JSONL records in `{Path(eval_dir).as_posix()}/`. {_commit_headline(rows)}".rstrip(),
        "Intervals are 95 %: Wilson for rates, Student-t for means. Execution time is simulated robot motion (planning and inference excluded), over",
        "successful episodes. Visibility gain per push is over the episodes that pushed. Episodes that raised an",
        "error (none unless the Errors column says so) count as failures and have no other measures. Refused",
        "pushes are those the planner found no plan for before the arm moved (not executed, not in Pushes).",
        "",
        "| Setting | Method | Episodes | Errors | Success | Grasp success | Final grasp visibility | Execution time (s) | Pushes | Refused pushes | Visibility gain per push |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['setting']} | {method_label(row['method'])} | {row['episodes']} | {row['errors']} "
            f"| {row['success'].rate_text()} "
            f"| {row['grasp_success'].text(100, ' %')} "
            f"| {row['visibility_final_grasp'].text(100, ' %')} "
            f"| {row['execution_time_s'].text()} (n={row['execution_time_s'].count}) "
            f"| {row['pushes'].text(digits=2)} "
            f"| {row['refused_pushes'].text(digits=2)} "
            f"| {row['gain_per_push'].text(100, ' pts', 2)} (n={row['gain_per_push'].count}) |"
        )
    lines += _paired_lines(paired)
    lines += _budget_lines(budgets, BUDGET_FIGURE)
    lines += _stall_lines(rows)
    lines += _loss_lines(rows)
    lines += _commit_lines(rows)
    lines += list(claims)
    md_path.write_text("\n".join(lines))
    estimates = ("success", "grasp_success", "visibility_final_grasp", "execution_time_s", "pushes", "refused_pushes", "gain_per_push")
    with csv_path.open("w", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(["setting", "method", "episodes", "errors"] + [f"{k}_{p}" for k in estimates for p in ("mean", "low", "high", "n")])
        for row in rows:
            values = []
            for key in estimates:
                e = row[key]
                values += [f"{e.value:.4f}", f"{e.low:.4f}", f"{e.high:.4f}", e.count]
            writer.writerow([row["setting"], row["method"], row["episodes"], row["errors"]] + values)


def _paired_lines(paired: list[dict]) -> list[str]:
    if not paired:
        return []
    lines = [
        "",
        "## Paired against random, on the same scenes",
        "",
        "Each method minus `random` on the scenes both ran (same seed or scene file); scenes only one of the two ran",
        "are left out and counted. Success: Newcombe's hybrid score 95 % interval for a paired difference, and the",
        "exact two-sided McNemar p-value from the scenes only one of them placed. The other measures: paired Student-t 95 % intervals over the scenes",
        "where both count (gain per push: both pushed; execution time: both placed). The table above gives each",
        "row's own (unpaired) intervals.",
        "",
        "| Setting | Method | Scenes (unpaired) | Success difference | Placed only by this method / only by random | McNemar p "
        "| Gain per push | Final-grasp visibility | Pushes per episode | Refused pushes | Execution time, s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in paired:
        measures = [row["gain_difference"].text(100, " pts", 2), row["final_visibility_difference"].text(100, " pts"),
                    row["pushes_difference"].text(1, "", 2), row["refused_difference"].text(1, "", 2), row["time_difference"].text(1, "", 1)]
        counted = [f"{m} (n={row[k].count})" for m, k in zip(measures, PAIRED_MEASURES)]
        lines.append(
            f"| {row['setting']} | {method_label(row['method'])} | {row['scenes']} ({row['unpaired']}) "
            f"| {row['success_difference'].text(100, ' pts')} | {row['only_method']} / {row['only_baseline']} | {row['mcnemar_p']:.3f} | "
            + " | ".join(counted) + " |"
        )
    return lines
