"""Training curves of a DQN run, from its folder's CSV metrics (TorchRL's ``CSVLogger`` layout:
``<run>/metrics/scalars/<group>/<name>.csv``, one ``step,value`` line per logged value; the step is the
transition count).

- :func:`read_scalar`: one metric as (steps, values) arrays;
- :func:`moving_average`: the trailing mean used to smooth per-episode values;
- :func:`plot_training_curves`: the PNG committed beside a trained model (``scripts/plot_training.py``);
- :func:`plot_offline_curves`: the same for an offline refit (``TrainConfig.offline_updates``), against updates;
- :func:`plot_pretrain_curves`: a pre-training run's validations (``curve.jsonl``, :mod:`aer.learning.pretrain`);
- :func:`plot_run`: whichever of the three suits a run folder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from aer.episode.reward import grasped_from_reward


def read_scalar(run_dir: Path, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps (N,) int64, values (N,) float64) of metric ``name`` (e.g. ``'episode/return'``); empty if never logged."""
    path = Path(run_dir) / "metrics" / "scalars" / f"{name}.csv"
    if not path.is_file() or path.stat().st_size == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    data = np.loadtxt(path, delimiter=",", ndmin=2)
    return data[:, 0].astype(np.int64), data[:, 1].astype(np.float64)


def episode_grasps(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(transition (N,), grasped (N,) 0/1) per finished episode, from ``transitions.jsonl``: an episode
    ended by a successful grasp is one whose last step earned the grasp bonus
    (``aer.episode.reward.grasped_from_reward``: exact, grasped steps earn at least 0.9, others at most 0.7)."""
    import json

    path = Path(run_dir) / "transitions.jsonl"
    ends = [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []
    ends = [t for t in ends if t["done"]]
    return np.array([t["transition"] for t in ends], np.int64), np.array([float(grasped_from_reward(t["reward"])) for t in ends])


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """(N,) trailing mean over the last ``window`` values (fewer at the start)."""
    values = np.asarray(values, np.float64)
    sums = np.cumsum(np.concatenate([[0.0], values]))
    ends = np.arange(1, len(values) + 1)
    starts = np.maximum(ends - window, 0)
    return (sums[ends] - sums[starts]) / (ends - starts)


def plot_training_curves(run_dir: Path, path: Path, window: int = 50) -> None:
    """Three panels against transitions: visibility gain per push (episodes, smoothed over ``window``
    episodes, and the greedy validation rounds), return and grasp rate per episode (smoothed), and the
    TD loss (smoothed over ``window`` updates) with epsilon."""
    fig, axes = _panels(3, (15, 4))
    steps, gain = read_scalar(run_dir, "episode/visibility_gain_per_push")
    val_steps, val_gain = read_scalar(run_dir, "validation/visibility_gain_per_push")
    axes[0].plot(steps, 100 * moving_average(gain, window), label=f"training episodes ({window}-episode mean)")
    axes[0].plot(val_steps, 100 * val_gain, "o-", label="validation (greedy, 6 fixed scenes)")
    axes[0].set(title="target visibility gain per push", xlabel="transitions (pushes)", ylabel="points per push")
    axes[0].legend(fontsize=8)
    s, v = read_scalar(run_dir, "episode/return")
    axes[1].plot(s, moving_average(v, window), label=f"return ({window}-episode mean)")
    s, v = episode_grasps(run_dir)
    axes[1].plot(s, moving_average(v, window), label=f"grasped after a push ({window}-episode mean)")
    val_steps, val_grasp = read_scalar(run_dir, "validation/grasp_success")
    axes[1].plot(val_steps, val_grasp, "o-", label="validation grasp success")
    axes[1].set(title="episodes", xlabel="transitions (pushes)")
    axes[1].legend(fontsize=8)
    s, loss = read_scalar(run_dir, "train/loss")
    axes[2].plot(s, moving_average(loss, window), label=f"Huber TD loss ({window}-update mean)")
    s, eps = read_scalar(run_dir, "train/epsilon")
    axes[2].plot(s, eps, label="epsilon")
    axes[2].set(title="learning", xlabel="transitions (pushes)", yscale="log")
    axes[2].legend(fontsize=8)
    _save(fig, run_dir, path)


def plot_offline_curves(run_dir: Path, path: Path, window: int = 50) -> None:
    """Two panels against offline updates: the Huber TD loss (from ``updates.jsonl``, smoothed over
    ``window`` updates), and the greedy validation rounds' gain per push and grasp success
    (``offline/*`` metrics, logged with the update count as their step)."""
    import json

    losses = [json.loads(line)["loss"] for line in (Path(run_dir) / "updates.jsonl").read_text().splitlines()]
    fig, axes = _panels(2, (11, 4))
    axes[0].plot(np.arange(1, len(losses) + 1), moving_average(losses, window), label=f"Huber TD loss ({window}-update mean)")
    axes[0].set(title="learning", xlabel="offline updates", yscale="log")
    axes[0].legend(fontsize=8)
    steps, gain = read_scalar(run_dir, "offline/visibility_gain_per_push")
    axes[1].plot(steps, 100 * gain, "o-", label="gain per push, points")
    steps, grasp = read_scalar(run_dir, "offline/grasp_success")
    axes[1].plot(steps, 100 * grasp, "s--", label="grasp success, %")
    axes[1].set(title="validation (greedy, fixed scenes)", xlabel="offline updates", ylim=(0, 100))
    axes[1].legend(fontsize=8)
    _save(fig, run_dir, path)


def plot_pretrain_curves(run_dir: Path, path: Path) -> None:
    """Three panels against updates, one point per validation (``curve.jsonl``): the within-state
    Spearman(Q, gain) on the validation states; the gain of each state's highest-Q push beside the
    state's mean and best push; the batch's Huber and ranking losses at that update."""
    import json

    rows = [json.loads(line) for line in (Path(run_dir) / "curve.jsonl").read_text().splitlines()]
    updates = [r["update"] for r in rows]
    fig, axes = _panels(3, (15, 4))
    axes[0].plot(updates, [r["spearman"] for r in rows], "o-")
    axes[0].set(title="within-state Spearman(Q, gain), validation", xlabel="updates", ylim=(-0.1, 1.0))
    for key, label in (("chosen_gain_pts", "highest-Q push"), ("mean_gain_pts", "mean push"), ("best_gain_pts", "best push")):
        axes[1].plot(updates, [r[key] for r in rows], "o-" if key == "chosen_gain_pts" else "--", label=label)
    axes[1].set(title="gain of the pushes tried per validation state", xlabel="updates", ylabel="visibility points")
    axes[1].legend(fontsize=8)
    for key in ("huber", "rank"):
        axes[2].plot(updates, [r[key] for r in rows], "o-", label=f"{key} (the update's batch)")
    axes[2].set(title="training loss", xlabel="updates", yscale="log")
    axes[2].legend(fontsize=8)
    _save(fig, run_dir, path)


def plot_run(run_dir: Path, path: Path, window: int = 50) -> None:
    """The curves of a DQN run, an offline refit or a pre-training run (``curve.jsonl``), to ``path``."""
    if (Path(run_dir) / "curve.jsonl").is_file():
        return plot_pretrain_curves(run_dir, path)
    from aer.config import load_config
    from aer.learning.train_config import TrainConfig

    refit = load_config(TrainConfig, Path(run_dir) / "config.yaml").offline_updates > 0
    (plot_offline_curves if refit else plot_training_curves)(run_dir, path, window)


def _panels(count: int, size: tuple[float, float]):
    """A figure with ``count`` panels in a row (headless backend), and its axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(1, count, figsize=size)


def _save(fig, run_dir: Path, path: Path) -> None:
    """Title the figure with the run folder's name, write it to ``path`` (PNG) and free it."""
    import matplotlib.pyplot as plt

    fig.suptitle(Path(run_dir).name)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
