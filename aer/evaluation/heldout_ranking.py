"""How a model ranks pushes on states it was neither trained on nor chosen with: the ceiling's states.

The ceiling (``results/ceiling/states/``, :mod:`aer.evaluation.ceiling`) tried 16 valid pushes from
each of 100 held-out occluded start states (``aer.seeds.CEILING``) and recorded each push's gain. Here
each state is reset again (its seed, the ceiling's episode config), the model's Q of every executed push
is read at the start observation (:meth:`aer.learning.fcn.PushFCN.q_at`) and
:func:`aer.learning.pretrain.ranking_summary` gives the within-state Spearman(Q, gain) and the gain of
the highest-Q push against the state's mean and best. A state whose reset does not give the recorded
start visibility is counted and left out. Writes ``<out>.json`` and ``<out>.md``. Entry point:
``scripts/heldout_ranking.py``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from aer.config import check


@dataclass(frozen=True)
class HeldoutConfig:
    model: Path = Path("results/learned/model.pt")
    """The FCN (``model.pt`` or a run folder)."""
    ceiling_dir: Path = Path("results/ceiling/states")
    """The ceiling's per-state records (``states-*.jsonl``)."""
    out: Path = Path("results/learned/heldout_ranking")
    """Report path without suffix (``<out>.json``, ``<out>.md``)."""

    def __post_init__(self):
        check(any(Path(self.ceiling_dir).glob("states-*.jsonl")), "ceiling_dir", f"no states-*.jsonl in {self.ceiling_dir}: run scripts/ceiling.py")


def rank_states(config: HeldoutConfig, progress: bool = True) -> list[dict]:
    """Per ceiling state: seed, whether the reset matched, and the executed pushes' Q values and gains."""
    from tqdm import tqdm

    from aer.episode.env import AEReorientEnv
    from aer.evaluation.ceiling import CeilingConfig
    from aer.evaluation.ceiling_report import load_states
    from aer.learning.model_io import load_model

    net = load_model(config.model)
    records = load_states(config.ceiling_dir)
    env = AEReorientEnv(CeilingConfig().episode, seed=records[0]["seed"])
    rows = []
    for record in tqdm(records, desc="held-out states", disable=not progress):
        env.set_seed(record["seed"])
        start = env.reset()
        ran = [p for p in record["pushes"] if p["status"] == "ok"]
        action = torch.tensor([[p["action"] for p in ran]])
        with torch.no_grad():
            q = net.q_at(start["height"][None], start["target_mask"][None], action)[0].numpy()
        rows.append({"seed": record["seed"], "same_start": abs(float(start["visibility"]) - record["start_visibility"]) < 1e-6,
                     "q": q.tolist(), "gain": [p["gain"] for p in ran]})
    env.close()
    return rows


def write_report(config: HeldoutConfig, rows: list[dict], command: str) -> str:
    """``<out>.json`` (rows and summary) and ``<out>.md``; returns the markdown."""
    from aer.learning.pretrain import ranking_summary

    same = [r for r in rows if r["same_start"]]
    s = ranking_summary([np.array(r["q"]) for r in same], [np.array(r["gain"]) for r in same])
    text = "\n".join([
        f"# How `{config.model}` ranks pushes on held-out states", "",
        f"Made by `{command}`: the ceiling's start states (`{config.ceiling_dir}`, held-out occluded piles of "
        f"`aer.seeds.CEILING`, never trained on or chosen with), each reset again; {len(same)} of {len(rows)} resets "
        "gave the recorded start visibility and are used. Q is the model's at the start observation; gains are the "
        "recorded ones (the ceiling's 16 drawn valid pushes, executed ones only).", "",
        f"- Within-state Spearman(Q, gain), mean over {s['states']} states: {s['spearman']:.3f} (standard error {s['spearman_se']:.3f}).",
        f"- Each state's highest-Q push gains {s['chosen_gain_pts']:.1f} points; the state's mean push {s['mean_gain_pts']:.1f}, "
        f"its best {s['best_gain_pts']:.1f}.", "",
    ])
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_name(out.name + ".json").write_text(json.dumps({"command": command, "summary": s, "states": rows}) + "\n")
    out.with_name(out.name + ".md").write_text(text)
    return text
