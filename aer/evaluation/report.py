"""Table 1 and the figures, from the evaluation's JSONL records (``aer.evaluation.runner``).

Every number here is computed from the records; nothing is typed in. The paper's own numbers appear only
in a separate, labelled reference table.

- :func:`table1_rows`: one row per (setting, method) with the paper's columns: pick-and-place success rate
  (Wilson 95 % interval), target visibility at the final grasp (mean, t 95 % interval), robot execution
  time over successful episodes (mean, t 95 % interval), plus the mean visibility gain per push over
  episodes that pushed, and the episode counts.
- :func:`paired_rows`: each method against a baseline on the scenes both ran (same seed or scene file):
  the success difference (Newcombe's paired interval, McNemar's test) and the other measures' paired
  t 95 % intervals (:mod:`aer.evaluation.stats`), which remove the scene-to-scene spread the unpaired
  intervals carry.
- :func:`plot_challenging_visibility` (the paper's Fig. 7) and :func:`plot_grasp_vs_visibility` (Fig. 1).
- :func:`make_table`: all of them from a folder of records (``scripts/make_table.py``, :class:`TableConfig`).

A setting is read from each record (``scenes`` and ``num_objects``), so file names carry no meaning.
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aer.config import check
from aer.evaluation.lost_targets import place_loss
from aer.evaluation.stats import mcnemar_p, mean_interval, paired_success_interval, wilson_interval

METHOD_ORDER = ("none", "random", "heuristic", "learned", "lookahead")
PAPER_REFERENCE = (
    "| Setting | Method | Success | Final grasp visibility | Execution time |\n"
    "|---|---|---|---|---|\n"
    "| random, 12 objects | ReorientBot (no pushes) | 23.1 % | 84.6 % | |\n"
    "| random, 12 objects | AE-Reorient | 30.7 % | 88.7 % | +11.3 s vs no pushes |\n"
    "| challenging | ReorientBot (no pushes) | 0 % | | |\n"
    "| challenging | AE-Reorient | 16.7 % | +34.1 points | |\n"
)
"""The paper's reported numbers (from the design notes), shown for comparison only."""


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
        })
    return rows


def _grouped(records: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """The records per (setting, method), keys in table order: settings first-seen, methods in
    :data:`METHOD_ORDER`."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for record in records:
        groups.setdefault((setting_of(record), record["method"]), []).append(record)
    settings = list(dict.fromkeys(setting for setting, _ in groups))
    return {key: groups[key] for key in sorted(groups, key=lambda k: (settings.index(k[0]), _method_rank(k[1])))}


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


def _commit_lines(rows: list[dict]) -> list[str]:
    """The code-versions section: the commit most episodes name, the rows that did not run there alone,
    each row's episodes per commit, and each commit's rule for pushes with no plan."""
    totals, rules = Counter(), {}
    for row in rows:
        totals.update(row["commits"])
        rules.update(row["refusal_rules"])
    if not totals:
        return []
    named = [commit for commit, _ in totals.most_common() if commit != "not recorded"]
    if named:
        mixed = [f"{row['setting']} / {row['method']}" for row in rows if set(row["commits"]) != {named[0]}]
        headline = f"Every row ran at `{named[0]}`" + (f" except: {'; '.join(mixed)}." if mixed else ".")
    else:
        headline = "No record names its commit."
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


def _method_rank(method: str) -> int:
    return METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER)


def write_table1(rows: list[dict], md_path: Path, csv_path: Path, command: str, paired: list[dict] = (),
                 eval_dir: Path = Path("results/eval")) -> None:
    """Write the table as Markdown (with the command that made it from the records in ``eval_dir``, and
    the ``paired`` rows of :func:`paired_rows` in a section of their own) and as CSV (values and bounds)."""
    lines = [
        "# Table 1: pick-and-place in clutter",
        "",
        f"Made by `{command}` from the JSONL records in `{Path(eval_dir).as_posix()}/`. Intervals are 95 %: Wilson for rates,",
        "Student-t for means. Execution time is simulated robot motion (planning and inference excluded), over",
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
    lines += _loss_lines(rows)
    lines += _commit_lines(rows)
    lines += ["", "## The paper's reported numbers (for reference; not our runs)", "", PAPER_REFERENCE]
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


def plot_challenging_visibility(records: list[dict], path: Path, setting: str = "challenging") -> None:
    """Fig. 7: per scene of ``setting`` (sorted by the target's visibility at the start), that visibility
    (grey bar) and each method's at its final grasp (a marker per method: filled when the target was
    placed, hollow when not)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = [r for r in records if setting_of(r) == setting and "error" not in r]
    by_key = {(scene_key(r), r["method"]): r for r in chosen}
    methods = sorted({r["method"] for r in chosen}, key=_method_rank)
    start = {scene_key(r): r["visibility_start"] for r in chosen}
    scenes = sorted(start, key=lambda k: (start[k], k))
    fig, ax = plt.subplots(figsize=(min(16, max(7, 0.45 * len(scenes) + 3)), 4.2))
    x = np.arange(len(scenes))
    ax.bar(x, [100 * start[k] for k in scenes], 0.8, color="0.85")
    offsets = np.linspace(-0.25, 0.25, len(methods)) if len(methods) > 1 else [0.0]
    handles = [plt.Rectangle((0, 0), 1, 1, color="0.85", label="at start")]
    for method, dx, marker in zip(methods, offsets, "osD^v<>"):
        mine = [(i, by_key[(k, method)]) for i, k in enumerate(scenes) if (k, method) in by_key]
        line = ax.scatter([i + dx for i, _ in mine], [100 * r["visibility_final_grasp"] for _, r in mine], marker=marker, s=28,
                          label=method_label(method), zorder=3)
        colour = line.get_facecolor()[0]
        line.set_facecolors([colour if r["success"] else "none" for _, r in mine])
        line.set_edgecolors([colour] * len(mine))
        handles.append(plt.Line2D([], [], color=colour, marker=marker, linestyle="", label=method_label(method)))
    ax.set_xticks(x, [k.rsplit("_seed", 1)[-1] for k in scenes], rotation=60, fontsize=7)
    ax.set_xlabel("scene (seed), by visibility at the start")
    ax.set_ylabel("target visibility (%)")
    ax.set_ylim(0, 105)
    ax.set_title(f"{setting} ({len(scenes)} scenes): target visibility at the start (bar) and at the final grasp\n"
                 "(marker per method: filled = target placed, hollow = not)", fontsize=9)
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_grasp_vs_visibility(records: list[dict], path: Path, bins: int = 5) -> None:
    """Fig. 1: grasp success rate against the target's visibility at the final grasp, binned, one line per
    random-scene setting (6 and 12 objects), every method's final grasps pooled; Wilson intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    edges = np.linspace(0, 1, bins + 1)
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    settings = sorted({setting_of(r) for r in records if r.get("scenes", "random") == "random"})
    for setting in settings:
        chosen = [r for r in records if setting_of(r) == setting and "error" not in r]
        visibility = np.array([r["visibility_final_grasp"] for r in chosen])
        grasped = np.array([r["grasp_success"] for r in chosen], bool)
        index = np.clip(np.digitize(visibility, edges[1:-1]), 0, bins - 1)
        centres, rates, lows, highs, counts = [], [], [], [], []
        for b in range(bins):
            n = int((index == b).sum())
            if n == 0:
                continue
            e = wilson_interval(int(grasped[index == b].sum()), n)
            centres.append((edges[b] + edges[b + 1]) / 2 * 100)
            rates.append(e.value * 100)
            lows.append((e.value - e.low) * 100)
            highs.append((e.high - e.value) * 100)
            counts.append(n)
        ax.errorbar(centres, rates, yerr=[lows, highs], marker="o", capsize=3, label=f"{setting} ({len(chosen)} grasps)")
        for cx, cy, n in zip(centres, rates, counts):
            ax.annotate(f"n={n}", (cx, cy), textcoords="offset points", xytext=(4, -10), fontsize=7)
    ax.set_xlabel("target visibility at the grasp (%)")
    ax.set_ylabel("grasp success (%)")
    ax.set_xlim(0, 100)
    ax.set_ylim(-5, 105)
    ax.set_title("Grasp success against visibility")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    """Write ``table1.md``, ``table1.csv`` and (with ``figures``) the two figures into ``out_dir`` from the
    records in ``eval_dir``; ``command``: the command line, quoted in the table. Returns the number of
    records and the names of the files written."""
    records = load_records(config.eval_dir)
    check(len(records) > 0, "eval_dir", f"no records in {config.eval_dir}/*.jsonl: run scripts/evaluate.py first")
    config.out_dir.mkdir(parents=True, exist_ok=True)
    write_table1(table1_rows(records), config.out_dir / "table1.md", config.out_dir / "table1.csv", command, paired_rows(records), config.eval_dir)
    written = ["table1.md", "table1.csv"]
    if config.figures:
        wide = "challenging30" if any(setting_of(r) == "challenging30" for r in records) else "challenging"
        plot_challenging_visibility(records, config.out_dir / "fig7_challenging_visibility.png", wide)
        plot_grasp_vs_visibility(records, config.out_dir / "fig1_grasp_vs_visibility.png")
        written += ["fig7_challenging_visibility.png", "fig1_grasp_vs_visibility.png"]
    return len(records), written
