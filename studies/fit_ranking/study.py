"""Can the FCN learn to rank pushes from this many pushes? Fit it to pushes' rewards, rank held-out piles.

The question behind it: would several pushes from each start state (what :mod:`studies.push_ranking.study`
executes) teach the FCN to rank pushes better than DQN's data, one push per state? Both kinds of data fit
Q(s, a) to each push's own reward (the paper's reward of that push, no bootstrapping: gamma 0) with what
training uses (``train_config``'s network, batch size and learning rate; Huber loss, Adam, rotation
augmentation) for ``updates`` updates, batches drawn uniformly. Training data: the executed pushes of
push-ranking reports (each start state rebuilt by a reset), or ``train_transitions`` transitions drawn from
a training run's replay buffer. Held out: the piles of ``test_reports`` (no seed in common with the
training reports), whose executed pushes the fitted model ranks as a push-ranking rescore does. Writes the
model ``<out>.pt`` and the ranking report ``<out>.md`` / ``<out>.json`` (with the fit's losses). Entry
point: ``python -m studies.fit_ranking``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torch.nn import functional as F
from tqdm import tqdm

from aer.config import ConfigError, check, load_config
from aer.episode.env import AEReorientEnv
from aer.geometry import NUM_DIRECTIONS
from aer.learning.checkpoint import stored_transitions
from aer.learning.fcn import PushFCN, rotate_transition
from aer.learning.model_io import save_model
from aer.learning.replay import expand
from aer.learning.train_config import TrainConfig
from aer.preflight import preflight
from studies.push_ranking.study import RankingConfig, load_piles, start_state, summarize, with_q, write_report


@dataclass(frozen=True)
class FitConfig:
    """What the fit learns from, which piles it ranks, and where its model and report go."""

    train_reports: tuple[Path, ...] = ()
    """``python -m studies.push_ranking`` reports whose executed pushes are the training data (several per start state)."""
    train_run: Path | None = None
    """Or a ``scripts/train.py`` run folder whose stored transitions are (one push per state)."""
    train_transitions: int = 0
    """With ``train_run``: this many of its transitions, drawn without replacement (0: all)."""
    test_reports: tuple[Path, ...] = (Path("studies/push_ranking/push_ranking_refit.json"),)
    """``python -m studies.push_ranking`` reports whose piles the fitted model ranks."""
    train_config: Path = Path("configs/train.yaml")
    """Whose network, batch size and learning rate the fit uses."""
    updates: int = 2000
    """Gradient updates."""
    seed: int = 0
    """Seeds the weights, the batches, the subset of ``train_run`` and the augmentation."""
    out: Path = Path("studies/fit_ranking/fit/fit")
    """Output path without suffix: ``<out>.pt``, ``<out>.md``, ``<out>.json``."""

    def __post_init__(self):
        check(self.updates >= 1 and self.train_transitions >= 0, "updates", "need updates >= 1 and train_transitions >= 0")


def check_sources(config: FitConfig) -> None:
    """The training and test data exist (checked when the fit starts, so the defaults need none)."""
    check((len(config.train_reports) > 0) != (config.train_run is not None), "train_reports", "give --train-reports or --train-run (one of them)")
    missing = [str(p) for p in (*config.train_reports, *config.test_reports) if not Path(p).is_file()]
    check(not missing, "test_reports", f"no report {', '.join(missing)}: give .json files written by python -m studies.push_ranking")
    check(config.train_run is None or (Path(config.train_run) / "checkpoint.pt").is_file(), "train_run",
          f"{config.train_run} has no checkpoint.pt: give a run folder written by scripts/train.py")


class PushData:
    """Training pushes: ``batch(indices)`` gives a TensorDict with the observation keys, ``action`` and
    ``target`` (the push's reward); from a report's piles (``starts``, indexed by ``start_of_push``) or from a
    run's ``stored`` transitions (:func:`aer.learning.replay.compact` form)."""

    def __init__(self, actions: torch.Tensor, targets: torch.Tensor, *, starts: TensorDict | None = None, start_of_push: torch.Tensor | None = None,
                 stored: TensorDict | None = None):
        self.actions, self.targets = actions, targets
        self.starts, self.start_of_push, self.stored = starts, start_of_push, stored
        self.states = len(starts) if starts is not None else len(stored)

    def __len__(self) -> int:
        return len(self.actions)

    def batch(self, indices: np.ndarray) -> TensorDict:
        index = torch.as_tensor(indices)
        if self.stored is not None:
            td = expand(self.stored[index]).select("height", "target_mask", "action_mask")
        else:
            td = self.starts[self.start_of_push[index]]
        td["action"], td["target"] = self.actions[index], self.targets[index]
        return td


def report_data(piles: list[dict], env: AEReorientEnv) -> PushData:
    """The executed pushes of report piles, each with its pile's start state (one reset per pile)."""
    starts, start_of_push, actions, targets = [], [], [], []
    for pile in tqdm(piles, desc="training piles", unit="pile"):
        pushes = [p for p in pile["pushes"] if p["executed"]]
        if pushes:
            starts.append(start_state(env, pile).select("height", "target_mask", "action_mask"))
            start_of_push += [len(starts) - 1] * len(pushes)
            actions += [p["action"] for p in pushes]
            targets += [p["reward"] for p in pushes]
    return PushData(torch.tensor(actions), torch.tensor(targets, dtype=torch.float32), starts=torch.stack(starts), start_of_push=torch.tensor(start_of_push))


def run_data(run_dir: Path, count: int, rng: np.random.Generator) -> PushData:
    """``count`` transitions (0: all) of a training run's buffer, drawn without replacement, in stored order."""
    stored, _ = stored_transitions(run_dir)
    chosen = np.sort(rng.choice(len(stored), count, replace=False)) if 0 < count < len(stored) else np.arange(len(stored))
    subset = stored[torch.as_tensor(chosen)]
    return PushData(subset["action"].reshape(-1), subset["next", "reward"].reshape(-1).to(torch.float32), stored=subset)


def fit(net: PushFCN, data: PushData, updates: int, batch_size: int, lr: float, rng: np.random.Generator, generator: torch.Generator) -> list[float]:
    """Huber regression of Q(s, a) on the pushes' rewards, rotation-augmented; returns each update's loss."""
    optimizer, losses = torch.optim.Adam(net.parameters(), lr=lr), []
    for _ in tqdm(range(updates), desc="updates", unit="update"):
        td = rotate_transition(data.batch(rng.integers(len(data), size=batch_size)), torch.randint(NUM_DIRECTIONS, (batch_size,), generator=generator))
        loss = F.smooth_l1_loss(_q_of_actions(net, td), td["target"])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return losses


def data_loss(net: PushFCN, data: PushData, batch_size: int) -> float:
    """Mean Huber loss over every training push (unrotated)."""
    total = 0.0
    with torch.no_grad():
        for first in range(0, len(data), batch_size):
            td = data.batch(np.arange(first, min(first + batch_size, len(data))))
            total += F.smooth_l1_loss(_q_of_actions(net, td), td["target"], reduction="sum").item()
    return total / len(data)


def _q_of_actions(net: PushFCN, td: TensorDict) -> torch.Tensor:
    return net(td["height"], td["target_mask"]).gather(1, td["action"].reshape(-1, 1)).reshape(-1)


def main(config: FitConfig, command: str = "python -m studies.fit_ranking") -> None:
    """Fit, rank the test piles and write ``<out>.pt``, ``<out>.md`` and ``<out>.json``; ``command``: the
    command line as typed, for the report."""
    check_sources(config)
    train = load_config(TrainConfig, config.train_config)
    test_piles, episode_config = load_piles(config.test_reports)
    train_piles, train_episode_config = load_piles(config.train_reports) if config.train_reports else ([], episode_config)
    if train_episode_config != episode_config:
        raise ConfigError(f"training reports ran {train_episode_config}, test reports {episode_config}: their piles need one episode config")
    shared = {p["seed"] for p in train_piles} & {p["seed"] for p in test_piles}
    if shared:
        raise ConfigError(f"training and test reports share piles (seeds {sorted(shared)[:5]}...): hold out other piles")
    episode = load_config(TrainConfig, episode_config).episode
    preflight(asset_set=episode.task.asset_set)
    torch.manual_seed(config.seed)
    rng, generator = np.random.default_rng(config.seed), torch.Generator().manual_seed(config.seed + 1)
    env = AEReorientEnv(episode, seed=0)
    try:
        data = report_data(train_piles, env) if train_piles else run_data(Path(config.train_run), config.train_transitions, rng)
        net = PushFCN(train.network)
        before = data_loss(net, data, train.batch_size)
        losses = fit(net, data, config.updates, train.batch_size, train.lr, rng, generator)
        after = data_loss(net, data, train.batch_size)
        net.eval()
        piles = [with_q(pile, start_state(env, pile), net) for pile in tqdm(test_piles, desc="test piles", unit="pile")]
    finally:
        env.close()
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_model(net, train.network, out.parent / (out.name + ".pt"))
    fitted = {"train_pushes": len(data), "train_states": data.states, "updates": config.updates, "train_loss_before": before,
              "train_loss_after": after, "last_100_updates_loss": float(np.mean(losses[-100:])),
              "command": command}
    ranking = RankingConfig(model=out.parent / (out.name + ".pt"), train_config=episode_config, rescore=config.test_reports, out=out)
    write_report(ranking, piles, summarize(piles), fitted)
    print(f"train loss {before:.3f} -> {after:.3f}; report -> {out}.md")
