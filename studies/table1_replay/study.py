"""Do Table 1's records still describe main? A few of its episodes replayed at today's code, each compared
with its record field for field (wall-clock fields and where the scene file sat aside).

Table 1 (``results/table1.md``) ran every row at one commit; later commits changed ``aer/`` in the table's
tools, the demo's default scene, the online trainer, two pre-training options and the reach maps' seeding.
This checks that none of that changed an episode: ``EPISODES`` are replayed with ``scripts/evaluate.py``
(fresh worker processes, as the table ran) and each replayed record is matched with the table's record of
the same method and scene.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from aer.evaluation.runner import MACHINE_FIELDS

RECORDS = Path("results/eval")
"""Table 1's records (one JSONL per method and scene set)."""
WALL_CLOCK = MACHINE_FIELDS | {"scene_file", "scenes", "episode"}
"""Fields that measure the machine, the checkout or where the scene file sat (and its index there), not the episode."""
EPISODES = [
    ("learned", ["--scenes", "random", "--first-seed", "59", "--episodes", "1"], []),
    ("learned", ["--scenes", "{occluded}"], ["occluded/occluded_00_seed800000.json", "occluded/occluded_01_seed800001.json"]),
    ("random", ["--scenes", "{occluded}"], ["occluded/occluded_00_seed800000.json", "occluded/occluded_01_seed800001.json"]),
    ("learned", ["--config", "configs/eval_decisive.yaml", "--scenes", "{decisive}"], ["decisive/decisive_00_seed1000003.json"]),
]
"""(method, evaluate.py's arguments, the shipped scene files to copy into the scene folder it names)."""


def replay(out: Path) -> None:
    """Run every entry of :data:`EPISODES` into ``out`` (one worker each; scene files copied under ``out/scenes``)."""
    for method, args, scene_files in EPISODES:
        folders = {}
        for scene in scene_files:
            folder = out / "scenes" / Path(scene).parent.name
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copy(Path("tasks/scenes") / scene, folder)
            folders[folder.name] = str(folder)
        args = [a.format(**folders) for a in args]
        subprocess.run([sys.executable, "scripts/evaluate.py", "--method", method, "--workers", "1", "--out-dir", str(out), *args], check=True)


def key(record: dict) -> tuple:
    """A record's method and scene: its scene file's name, or its random pile's size and seed (the 6- and
    12-object piles share seeds)."""
    return record["method"], Path(record["scene_file"]).name if "scene_file" in record else f"{record['num_objects']} objects, seed {record['seed']}"


def compare(out: Path, records: Path = RECORDS) -> list[dict]:
    """Each replayed record of ``out`` beside Table 1's record of the same method and scene: ``same`` when
    every field but :data:`WALL_CLOCK` is equal, else the fields that differ (replayed, recorded)."""
    table = {key(r): r for f in sorted(records.glob("*.jsonl")) for r in map(json.loads, f.read_text().splitlines())}
    rows = []
    for f in sorted(out.glob("*.jsonl")):
        for replayed in map(json.loads, f.read_text().splitlines()):
            recorded = table[key(replayed)]
            differ = {k: (replayed.get(k), recorded.get(k)) for k in set(replayed) | set(recorded)
                      if k not in WALL_CLOCK and replayed.get(k) != recorded.get(k)}
            rows.append({"method": replayed["method"], "scene": key(replayed)[1], "success": replayed["success"],
                         "recorded_commit": recorded.get("commit"), "same": not differ, "differ": differ})
    return rows


def report(rows: list[dict], command: str) -> str:
    """The Markdown report of :func:`compare`'s rows."""
    same = sum(r["same"] for r in rows)
    lines = [f"Made by `{command}`. {same} of {len(rows)} replayed episodes equal their Table 1 record field for field "
             "(wall-clock fields aside).", "", "| method | scene | placed | recorded at | replay |", "|---|---|---|---|---|"]
    for r in rows:
        verdict = "same" if r["same"] else "differs: " + "; ".join(f"`{k}` {a} (recorded {b})" for k, (a, b) in sorted(r["differ"].items()))
        lines.append(f"| {r['method']} | {r['scene']} | {r['success']} | `{r['recorded_commit']}` | {verdict} |")
    return "\n".join(lines) + "\n"
