"""The figures of Table 1's records (``aer.evaluation.report``): the paper's Fig. 7 and Fig. 1, and success
within a push budget. Each reads the records or the report's rows and writes one PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aer.evaluation.report import BUDGETS, method_label, method_rank, scene_key, setting_of
from aer.evaluation.stats import wilson_interval


def plot_challenging_visibility(records: list[dict], path: Path, setting: str = "challenging") -> None:
    """Fig. 7: per scene of ``setting`` (sorted by the target's visibility at the start), that visibility
    (grey bar) and each method's at its final grasp (a marker per method: filled when the target was
    placed, hollow when not)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = [r for r in records if setting_of(r) == setting and "error" not in r]
    by_key = {(scene_key(r), r["method"]): r for r in chosen}
    methods = sorted({r["method"] for r in chosen}, key=method_rank)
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


def plot_success_within_budget(rows: list[dict], path: Path) -> None:
    """Success within k pushes against k (:data:`aer.evaluation.report.BUDGETS`), one panel per setting
    and one line per method, with Wilson 95 % bands; ``rows``: :func:`aer.evaluation.report.budget_rows`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = list(dict.fromkeys(row["setting"] for row in rows))
    methods = sorted({row["method"] for row in rows}, key=method_rank)
    colours = {m: f"C{i}" for i, m in enumerate(methods)}  # one colour per method across the panels
    fig, axes = plt.subplots(1, len(settings), figsize=(3.2 * len(settings) + 3.0, 3.4), sharey=True, squeeze=False)
    for ax, setting in zip(axes[0], settings):
        mine = [r for r in rows if r["setting"] == setting]
        for row in mine:
            budgets = [b for b in BUDGETS if b in row["within"]]
            within = [row["within"][b] for b in budgets]
            colour = colours[row["method"]]
            ax.plot(budgets, [100 * e.value for e in within], marker="o", color=colour)
            ax.fill_between(budgets, [100 * e.low for e in within], [100 * e.high for e in within], color=colour, alpha=0.12)
        counts = sorted({r["within"][0].count for r in mine})
        ax.set(title=f"{setting}\n({'/'.join(map(str, counts))} episodes a method)", xlabel="push budget", xticks=BUDGETS, ylim=(0, 102))
        ax.title.set_fontsize(9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("placed within the budget (%)")
    handles = [plt.Line2D([], [], color=colours[m], marker="o", label=method_label(m)) for m in methods]
    fig.legend(handles=handles, fontsize=7, loc="center right")
    fig.tight_layout(rect=(0, 0, 1 - 2.9 / (3.2 * len(settings) + 3.0), 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
