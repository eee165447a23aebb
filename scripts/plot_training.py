"""Training curves of a run folder as a PNG.

    python scripts/plot_training.py --run-dir runs/train__0__20261214-232042 --out results/archive/learned_dqn_run2/training_curve.png

A run with offline updates (configs/train_refit.yaml) gets its loss and validation against updates; a
pre-training run (scripts/pretrain.py: it holds curve.jsonl) its validations against updates.
"""

from dataclasses import dataclass
from pathlib import Path

from aer.config import check
from aer.preflight import require_repo_root


@dataclass(frozen=True)
class PlotConfig:
    run_dir: Path | None = None
    """A folder written by scripts/train.py (it holds metrics/scalars/); required."""
    out: Path = Path("runs/training_curve.png")
    """The PNG to write."""
    window: int = 50
    """Episodes (or updates) in the moving average."""

    def __post_init__(self):
        if self.run_dir is not None:
            run = Path(self.run_dir)
            check((run / "metrics" / "scalars").is_dir() or (run / "curve.jsonl").is_file(), "run_dir",
                  f"{self.run_dir} has no metrics/scalars/ nor curve.jsonl: give a folder written by scripts/train.py or scripts/pretrain.py")
        check(self.window >= 1, "window", "must be at least 1")


if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.evaluation.curves import plot_run

    config = parse_cli(PlotConfig, description=__doc__)
    if config.run_dir is None:
        raise SystemExit("error: --run-dir is required: a folder written by scripts/train.py, e.g. runs/train__0__<time>")
    plot_run(config.run_dir, config.out, config.window)
    print(f"training curves -> {config.out}")
