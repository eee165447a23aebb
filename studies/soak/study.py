"""Soak run: consecutive training transitions, then evaluation episodes, with resident memory sampled.

Each part runs the real entry point in a child process (``scripts/train.py``, ``scripts/evaluate.py``), as
a user runs it; the parent samples the child's memory from ``/proc`` every ``sample_s`` seconds and writes
``<out_dir>/report.md``, ``memory.csv`` and ``memory.png``. Growth is measured from the end of the warm-up
(the first ``warmup_transitions`` transitions: first render, optimizer state, buffer files) to the end.
Entry point: ``python -m studies.soak``.
"""

import csv
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from aer import seeds
from aer.benchmark.timing import memory_mib
from aer.config import check
from aer.preflight import REPO_ROOT


@dataclass(frozen=True)
class SoakConfig:
    """How long each part runs, how often memory is sampled, and where the report goes."""

    transitions: int = 200
    """Consecutive training transitions (the training preset, fresh run, no validation rounds)."""
    episodes: int = 50
    """Evaluation episodes (heuristic pushes, random 12-object piles from the first seed of ``aer.seeds.SOAK``)."""
    workers: int = 2
    """Evaluation worker processes."""
    warmup_transitions: int = 80
    """Transitions before the memory baseline is taken: past the first update (``learning_starts`` = 64:
    gradients and optimizer state appear) and the first checkpoint (the replay storage files get mapped)."""
    sample_s: float = 5.0
    """Seconds between memory samples."""
    out_dir: Path = Path("studies/soak")
    """Where the report goes (the training run and the records go to <out_dir>/work/, not committed)."""
    report_only: bool = False
    """Rewrite the report from ``<out_dir>/parts.json`` (the samples of the last run) without running anything."""

    def __post_init__(self):
        check(self.transitions > self.warmup_transitions >= 1, "warmup_transitions", "need 1 <= warmup_transitions < transitions")
        check(self.episodes >= 1 and self.workers >= 1, "episodes", "episodes and workers must be at least 1")
        check(self.sample_s > 0, "sample_s", "must be > 0")


def run_sampled(command: list[str], sample_s: float, progress) -> tuple[int, list[dict], float]:
    """Run ``command``; every ``sample_s`` record {time_s, progress(), rss, anon, file}. Returns (exit code, samples, wall s)."""
    start = time.perf_counter()
    child = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    samples = []
    while child.poll() is None:
        memory = memory_mib(child.pid)
        if memory:
            samples.append({"time_s": round(time.perf_counter() - start, 1), "progress": progress(), **memory})
        time.sleep(sample_s)
    stderr = child.stderr.read()
    if child.returncode != 0:
        print(stderr[-3000:], file=sys.stderr)
    return child.returncode, samples, time.perf_counter() - start


def count_lines(folder: Path, pattern: str) -> int:
    """Lines in the files of ``folder`` matching the glob ``pattern`` (records or transitions so far)."""
    return sum(len(p.read_text().splitlines()) for p in folder.glob(pattern))


def training_part(config: SoakConfig, work: Path) -> dict:
    runs = work / "runs"
    command = [sys.executable, "scripts/train.py", "--config", "configs/train.yaml", "--total-transitions", str(config.transitions),
               "--validate-every", "0", "--no-wandb", "--runs-root", str(runs)]
    code, samples, wall = run_sampled(command, config.sample_s, lambda: count_lines(runs, "*/transitions.jsonl"))
    done = count_lines(runs, "*/transitions.jsonl")
    return {"name": "training", "command": " ".join(command[1:]), "exit_code": code, "units": done, "unit": "transitions",
            "wall_s": wall, "samples": samples, "warmup": config.warmup_transitions}


def evaluation_part(config: SoakConfig, work: Path) -> dict:
    out = work / "eval"
    command = [sys.executable, "scripts/evaluate.py", "--method", "heuristic", "--scenes", "random", "--episodes", str(config.episodes),
               "--first-seed", str(seeds.SOAK.first), "--workers", str(config.workers), "--out-dir", str(out)]
    code, samples, wall = run_sampled(command, config.sample_s, lambda: count_lines(out, "*.jsonl"))
    records = [json.loads(line) for line in (out / "heuristic__random-12obj.jsonl").read_text().splitlines()] if code == 0 else []
    errors = [r for r in records if r.get("error")]
    return {"name": "evaluation (parent process; each episode runs in a fresh child)", "command": " ".join(command[1:]), "exit_code": code,
            "units": len(records), "unit": "episodes", "errors": len(errors), "wall_s": wall, "samples": samples, "warmup": 1}


def growth(part: dict, window: int = 5) -> dict:
    """Per kind: the median of the first ``window`` samples after the warm-up, of the last ``window`` before
    the last unit of work (training's closing checkpoint copies the buffer then), and the relative growth
    (medians, so that a sample taken while a periodic checkpoint copies the buffer does not decide)."""
    import statistics

    final = max((s["progress"] for s in part["samples"]), default=0)
    after = [s for s in part["samples"] if part["warmup"] <= s["progress"] < final]  # not the closing checkpoint's copy
    if len(after) < 2 * window:
        return {}
    out = {}
    for kind in ("rss", "anon", "file"):
        first, last = statistics.median(s[kind] for s in after[:window]), statistics.median(s[kind] for s in after[-window:])
        out[kind] = (first, last, (last - first) / first if first else float("nan"))
    return out


def write_report(config: SoakConfig, parts: list[dict], command: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = config.out_dir
    out.mkdir(parents=True, exist_ok=True)
    (out / "parts.json").write_text(json.dumps({"command": command, "parts": parts}))
    with (out / "memory.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["part", "time_s", "progress", "rss_mib", "anon_mib", "file_mib"])
        for part in parts:
            for s in part["samples"]:
                writer.writerow([part["unit"], s["time_s"], s["progress"], round(s["rss"], 1), round(s["anon"], 1), round(s["file"], 1)])
    fig, axes = plt.subplots(1, len(parts), figsize=(6 * len(parts), 4), squeeze=False)
    lines = ["# Soak run", "", f"Made by `{command}`. Memory is resident memory of the child process, MiB: total, anonymous (heap) and",
             "file-backed (memory-mapped files such as the replay buffer's storage). Growth: median of the first 5 samples after",
             "the warm-up to the median of the last 5 before the last unit of work (the closing checkpoint). Goal: under 10 %.", ""]
    for ax, part in zip(axes[0], parts):
        x = [s["progress"] for s in part["samples"]]
        for kind in ("rss", "anon", "file"):
            ax.plot(x, [s[kind] for s in part["samples"]], label=kind)
        ax.set(title=part["name"], xlabel=part["unit"], ylabel="MiB")
        ax.legend()
        lines += [f"## {part['name']}", "", f"- command: `{part['command']}`",
                  f"- exit code {part['exit_code']}; {part['units']} {part['unit']} in {part['wall_s'] / 60:.1f} min"
                  + (f"; {part['errors']} errored episodes" if "errors" in part else "")]
        for kind, (start, end, rel) in growth(part).items():
            verdict = "met" if rel < 0.10 else "NOT met"
            lines.append(f"- {kind}: {start:.0f} -> {end:.0f} MiB after warm-up ({part['warmup']} {part['unit']}): {100 * rel:+.1f} % ({verdict})")
        lines.append("")
    fig.tight_layout()
    fig.savefig(out / "memory.png", dpi=100)
    (out / "report.md").write_text("\n".join(lines))



def run_soak(config: SoakConfig, command: str) -> Path:
    """Both parts, then the report (or the report alone from the saved samples, with ``report_only``);
    ``command``: the command line, for the report. Returns the report's path."""
    if config.report_only:
        saved = json.loads((config.out_dir / "parts.json").read_text())
        write_report(config, saved["parts"], saved["command"])
    else:
        work = config.out_dir / "work"
        write_report(config, [training_part(config, work), evaluation_part(config, work)], command)
    return config.out_dir / "report.md"
