"""What one exact branch costs on one core, at this checkout against a baseline commit's worktree, on the
same benchmark piles in the same run, and whether every label is unchanged (issue 38).

Each pile (the branching collector's benchmark piles, ``aer.benchmark.collector_rate.FIRST_SEED`` + 1000 on)
runs once per checkout in a fresh process (``studies/branch_cost/pile.py``: ``collect_pile`` with the
collector's defaults), one process at a time with one renderer and math thread (``LP_NUM_THREADS``,
``OMP_NUM_THREADS``), alternating which checkout goes first. A branch's cost is its ``push_wall_s`` (restore,
push primitive with its planning, the look after it); its parts come from ``push_timing_s``. Labels are
unchanged when every array of the two records but the wall times is equal, element for element.

Entry point: ``python -m studies.branch_cost --baseline /path/to/worktree``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aer.benchmark.collector_rate import FIRST_SEED
from aer.config import ConfigError, check
from aer.preflight import REPO_ROOT

PARTS = ("restore", "planning", "primitive", "look")
"""The columns of a pile record's ``push_timing_s`` (planning is part of the primitive)."""
WALL_ARRAYS = ("push_wall_s", "push_timing_s")
WALL_META = ("wall_s", "started", "finished", "commit")


@dataclass(frozen=True)
class BranchCostConfig:
    """The baseline worktree, the piles and where the report goes."""

    baseline: Path = Path("../wt_560c8f5")
    """A worktree of the baseline commit (``git worktree add ../wt_560c8f5 560c8f5``) with ``aer_tasks`` linked
    to its ``tasks`` (``ln -s tasks ../wt_560c8f5/aer_tasks``)."""
    piles: int = 4
    floor: bool = True
    """Also profile each pile at this checkout (``studies/branch_cost/floor.py``): the branch's time by what runs
    it, and its floor at unchanged labels (PhysX's steps and SAPIEN's pictures) against the baseline's branch."""
    out: Path = Path("studies/branch_cost/report.md")

    def __post_init__(self):
        check(self.piles >= 1, "piles", f"must be >= 1, got {self.piles}")


def run(config: BranchCostConfig, command: str) -> dict:
    """Run every pile at both checkouts, write the report (``out`` and ``out`` with .json) and return its data."""
    checkouts = {"baseline": config.baseline.resolve(), "current": REPO_ROOT}
    commits = {name: _checked_commit(path) for name, path in checkouts.items()}
    piles = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, seed in enumerate(range(FIRST_SEED + 1000, FIRST_SEED + 1000 + config.piles)):
            order = ("baseline", "current") if i % 2 == 0 else ("current", "baseline")
            records = {name: _run_pile(checkouts[name], seed, Path(tmp, f"{name}_{seed}.npz")) for name in order}
            piles.append(_compare(seed, records["baseline"], records["current"]))
            if config.floor:
                piles[-1]["floor"] = _profile_pile(seed, Path(tmp, f"floor_{seed}.json"))
            print(f"pile {seed}: {piles[-1]['branches']} branches, {piles[-1]['ms']['current']['branch']:.0f} ms against "
                  f"{piles[-1]['ms']['baseline']['branch']:.0f} ms, labels {'unchanged' if piles[-1]['labels_equal'] else 'CHANGED'}",
                  file=sys.stderr)
    data = {"command": command, "commits": commits, "machine": f"{platform.machine()}, {os.cpu_count()} cores", "piles": piles,
            "mean_ms": {name: _pooled(piles, name) for name in checkouts}}
    data["ratio"] = data["mean_ms"]["current"]["branch"] / data["mean_ms"]["baseline"]["branch"]
    if config.floor:
        data["floor_ms"] = _pooled_floor(piles)
    config.out.parent.mkdir(parents=True, exist_ok=True)
    config.out.with_suffix(".json").write_text(json.dumps(data, indent=1) + "\n")
    config.out.write_text(_report(data))
    return data


def _checked_commit(checkout: Path) -> str:
    """The commit of ``checkout``, after checking that its ``aer`` and ``aer_tasks`` import from it."""
    if not (checkout / "aer").is_dir():
        raise ConfigError(f"{checkout} is not a checkout of this project: make one with `git worktree add {checkout} <commit>`")
    probe = subprocess.run([sys.executable, "-c", "import aer, aer_tasks; print(aer.__file__); print(aer_tasks.__file__)"],
                           capture_output=True, text=True, env=_environment(checkout), cwd=checkout)
    found = [Path(p).resolve() for p in probe.stdout.split()]
    if probe.returncode != 0 or len(found) != 2 or not all(checkout in p.parents for p in found):
        raise ConfigError(f"{checkout}'s aer and aer_tasks must import from it (found {found or probe.stderr[-300:]}): "
                          f"link its tasks with `ln -s tasks {checkout}/aer_tasks`")
    return subprocess.run(["git", "-C", str(checkout), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()


def _environment(checkout: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(checkout), "LP_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def _run_pile(checkout: Path, seed: int, out: Path) -> tuple[dict, dict]:
    """Pile ``seed`` in a fresh process at ``checkout``: (arrays, meta)."""
    done = subprocess.run([sys.executable, str(REPO_ROOT / "studies/branch_cost/pile.py"), str(seed), str(out)],
                          capture_output=True, text=True, env=_environment(checkout), cwd=checkout)
    if done.returncode != 0:
        raise RuntimeError(f"pile {seed} at {checkout} failed: {done.stderr[-2000:]}")
    with np.load(out) as arrays:
        return dict(arrays), json.loads(out.with_suffix(".json").read_text())


def _profile_pile(seed: int, out: Path) -> dict:
    """Pile ``seed`` at this checkout in a fresh process with every branch under cProfile (floor.py's JSON)."""
    done = subprocess.run([sys.executable, str(REPO_ROOT / "studies/branch_cost/floor.py"), str(seed), str(out)],
                          capture_output=True, text=True, env=_environment(REPO_ROOT), cwd=REPO_ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"profiling pile {seed} failed: {done.stderr[-2000:]}")
    return json.loads(out.read_text())


def _pooled_floor(piles: list[dict]) -> dict:
    """ms per branch of each class over every profiled branch, and the floor (physics + render)."""
    branches = sum(p["floor"]["branches"] for p in piles)
    ms = {c: 1e3 * sum(p["floor"]["seconds"][c] for p in piles) / branches for c in piles[0]["floor"]["seconds"]}
    calls = {c: sum(p["floor"]["calls"][c] for p in piles) / branches for c in piles[0]["floor"]["calls"]}
    return {**ms, "profiled_branch": 1e3 * sum(p["floor"]["profiled_wall_s"] for p in piles) / branches,
            "floor": ms["physics"] + ms["render"], "calls_per_branch": calls}


def _compare(seed: int, baseline: tuple[dict, dict], current: tuple[dict, dict]) -> dict:
    """One pile's label equality and each checkout's mean branch cost and parts, ms."""
    (a, meta_a), (b, meta_b) = baseline, current
    differ = sorted(name for name in set(a) | set(b) if name not in WALL_ARRAYS and not (name in a and name in b and np.array_equal(a[name], b[name])))
    differ += [f"meta.{k}" for k in set(meta_a) | set(meta_b) if k not in WALL_META and meta_a.get(k) != meta_b.get(k)]
    return {"seed": seed, "branches": int(len(b["push_wall_s"])), "labels_equal": not differ, "differ": differ,
            "ms": {"baseline": _branch_ms(a), "current": _branch_ms(b)}}


def _branch_ms(arrays: dict) -> dict:
    timing = arrays["push_timing_s"]
    return {"branch": 1e3 * float(arrays["push_wall_s"].mean()), **{p: 1e3 * float(timing[:, i].mean()) for i, p in enumerate(PARTS)},
            "sum_s": float(arrays["push_wall_s"].sum())}


def _pooled(piles: list[dict], name: str) -> dict:
    """Mean over every branch of every pile, ms."""
    n = np.array([p["branches"] for p in piles], float)
    return {key: float(np.sum([p["ms"][name][key] for p in piles] * n) / n.sum()) for key in ("branch", *PARTS)}


def _report(data: dict) -> str:
    base, cur = data["mean_ms"]["baseline"], data["mean_ms"]["current"]
    branches = sum(p["branches"] for p in data["piles"])
    unchanged = sum(p["labels_equal"] for p in data["piles"])
    lines = [
        "# The cost of one exact branch, against a baseline commit",
        "",
        f"Made by `{data['command']}`: baseline `{data['commits']['baseline']}`, current `{data['commits']['current']}`, "
        f"{data['machine']}; {len(data['piles'])} benchmark piles, {branches} branches, each pile once per checkout in a fresh "
        "process with one thread, alternating which went first.",
        "",
        f"**Labels unchanged on {unchanged} of {len(data['piles'])} piles. A branch costs {cur['branch']:.0f} ms against "
        f"{base['branch']:.0f} ms: {data['ratio']:.2f}x.**",
        "",
        "| ms per branch (mean) | baseline | current | current / baseline |",
        "|---|---:|---:|---:|",
    ]
    for key in ("branch", *PARTS):
        label = {"branch": "whole branch", "planning": "  of the primitive: planning"}.get(key, key)
        lines.append(f"| {label} | {base[key]:.0f} | {cur[key]:.0f} | {cur[key] / max(base[key], 1e-9):.2f} |")
    if "floor_ms" in data:
        lines += _floor_lines(data["floor_ms"], base["branch"])
    lines += ["", "| pile | branches | baseline ms | current ms | labels |", "|---:|---:|---:|---:|---|"]
    for p in data["piles"]:
        lines.append(f"| {p['seed']} | {p['branches']} | {p['ms']['baseline']['branch']:.0f} | {p['ms']['current']['branch']:.0f} | "
                     + ("unchanged" if p["labels_equal"] else "differ: " + ", ".join(p["differ"])) + " |")
    return "\n".join(lines) + "\n"


def _floor_lines(floor: dict, baseline_ms: float) -> list[str]:
    """The report's section on the profiled branches (``floor.py``)."""
    return [
        "",
        f"**The floor at unchanged labels.** The same piles at the current checkout with every branch under cProfile "
        f"(`studies/branch_cost/floor.py`; a branch takes {floor['profiled_branch']:.0f} ms profiled), its exclusive time "
        "by what runs it. An exact branch runs the env's own PhysX steps and takes the env's own pictures (as it takes them now): "
        f"those cost **{floor['floor']:.0f} ms, {floor['floor'] / baseline_ms:.2f}x the baseline's branch**.",
        "",
        "| ms per branch, profiled | physics (PhysX step) | render (SAPIEN pictures) | planning (mplib) | rest |",
        "|---|---:|---:|---:|---:|",
        f"| current | {floor['physics']:.0f} | {floor['render']:.0f} | {floor['planning']:.0f} | {floor['rest']:.0f} |",
        "",
        f"Calls per branch: {floor['calls_per_branch']['physics']:.0f} PhysX steps, {floor['calls_per_branch']['render']:.0f} "
        "picture calls (a picture taken, each of its textures read back, render poses synced). cProfile's own cost falls "
        "on the rest (a call's bookkeeping); the other three are few long calls.",
    ]
