"""The training loggers (aer.learning.trainer.make_loggers): TorchRL's CSV logger in the run folder and a real
offline wandb run under wandb_offline/, with what was logged in it."""

import pytest

from aer.learning.trainer import make_loggers

pytestmark = pytest.mark.slow  # wandb starts its service process (a few seconds)


def test_an_offline_wandb_run_and_the_csv_metrics_are_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # wandb_offline/ is relative to the working directory, as from the repository root
    monkeypatch.setenv("WANDB_MODE", "offline")
    run_dir = tmp_path / "runs" / "pretrain__0__test"
    run_dir.mkdir(parents=True)
    csv, wandb = make_loggers(True, run_dir)
    for step in range(3):
        for logger in (csv, wandb):
            logger.log_scalar("validation/spearman", 0.1 * step, step=step)
    wandb.experiment.finish()
    (run,) = (tmp_path / "wandb_offline" / "wandb").glob("offline-run-*")
    (log,) = run.glob("run-*.wandb")
    assert log.stat().st_size > 0 and b"validation/spearman" in log.read_bytes()
    (metrics,) = (run_dir / "metrics").rglob("validation/spearman.csv")
    assert [line.split(",")[0] for line in metrics.read_text().split()] == ["0", "1", "2"]
