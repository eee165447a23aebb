"""Supervised pre-training of the push FCN on the push dataset: many labelled pushes per forward pass.

Each update draws ``states_per_update`` (state, target) groups of the training dataset
(:mod:`aer.learning.push_groups`: every push tried from one saved state, relabelled for one object),
computes the FCN's Q of each group's pushes in one pass, and fits (:class:`aer.learning.push_loss.GroupLoss`)

- the env's reward of each push with TorchRL's ``DQNLoss`` (Huber to the TD(0) target at gamma 0: a branch
  label is a terminal transition, its reward its target, since every push is followed by a fresh look and
  choice), plus
- ``rank_weight`` x a ranking loss within the group (``rank_loss``: RankNet on the pairs whose visibility
  gains differ by more than ``rank_margin``, or ListNet over the group's pushes): the paper's reward is a
  step function of the gain, and this keeps its order inside a step.

Model selection uses only the validation push data (``configs/collect_val.yaml``: validation seeds, 16
pushes per occluded start state; the episode's own target), never trained on: every ``validate_every``
updates, :func:`rank_metrics` gives the mean within-state Spearman(Q, gain) and the gain of each state's
highest-Q push against the state's mean and best; the run keeps the model of the best Spearman
(``model.pt``) and the last one (``last.pt``).

A run folder (``runs/<name>__<seed>__<time>/``) holds ``config.yaml``, ``checkpoint.pt`` (weights,
optimiser, update count, the best score; written at each validation), ``curve.jsonl`` (one line per
validation, naming the commit of the code that made it; also sent to TorchRL's CSV logger, ``metrics/``,
and an offline wandb run) and the models. Each update's augmentation draws from
``numpy.random.default_rng([seed, update])`` and its groups from TorchRL's replay buffer
(``aer.learning.push_groups.group_replay``: each group once per epoch), whose sampler and generator the
checkpoint carries, so a resumed run makes the same updates as an uninterrupted one. Entry point:
``scripts/pretrain.py``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from tensordict import TensorDict

from aer.config import ConfigError, check, dump_config
from aer.geometry import ROI
from aer.learning.fcn import FCNConfig, PushFCN
from aer.learning.model_io import save_model
from aer.learning.push_groups import group_inputs, group_replay, input_tensors, mirror_batch, state_groups, turn_batch
from aer.learning.push_loss import GroupLoss, RankLoss, group_transitions
from aer.learning.trainer import make_loggers
from aer.pushdata.dataset import ObservationCache, PushDataset
from aer.pushdata.labels import GraspTerm
from aer.rundir import code_version

RESUMABLE_CHANGES = ("updates", "runs_root", "wandb")
"""Fields a resumed run may change (more updates); every other field must match the run's config."""


@dataclass(frozen=True)
class PretrainConfig:
    """One pre-training run (``configs/pretrain.yaml``)."""

    name: str = "pretrain"
    """Run name: the folder is ``<runs_root>/<name>__<seed>__<time>/``."""
    seed: int = 0
    """Seeds the weights, the batches and the augmentation."""
    dataset: Path = Path("data/push_data")
    """The training push data (training seeds only: ``aer.seeds.PUSH_DATA``)."""
    validation: Path = Path("data/push_data_val")
    """The validation push data (validation seeds only): chooses the model, never trains it."""
    cache_dir: Path = Path("runs/push_obs_cache")
    """Where the regenerated heightmaps of both datasets are cached (``<seed>.npz``; made once)."""
    more_data: tuple[Path, ...] = ()
    """More training push data beside ``dataset``, every pile of it trained on: the on-policy (DAgger) piles
    (``configs/collect_on_policy.yaml``: states the shipped policy reaches, after its own pick)."""
    max_piles: int = 500
    """Train on the first this many piles of ``dataset`` by seed (0: all; ``more_data`` is not counted): the data-size curve. The shipped
    model's 500 piles are the push data the issue's data-and-training budget affords."""
    targets: Literal["all", "own"] = "all"
    """Train on every object relabelled as the target ('all') or the episode's own target only ('own')."""
    max_visibility: float = 0.9
    """Train only on (state, target) groups whose target is less visible than this (the env pushes only
    below ``EpisodeConfig.explore_below_visibility``, 0.9). In the training data, 5,365 of 8,615 groups have
    their target at or above 0.9, where pushes gain 0.0 points on average with a within-state spread of
    0.9 points (against 14.0 below 0.5): nothing to rank, a dilution of the rest."""
    grasp_term: GraspTerm = "curve"
    """The reward's grasp term (``aer.pushdata.labels``): 'curve' (real grasps for the episode's target,
    the fitted visibility-to-grasp curve for the others) or 'none'."""
    updates: int = 3000
    """Gradient updates in all (a resumed run may raise it)."""
    states_per_update: int = 2
    """(state, target) groups per update."""
    directions_per_state: int = 4
    """With ``network.directions='rotate'``: the pushes of at most this many directions of each group are
    fitted per update (each direction is one rotated pass); 0: all of them."""
    lr: float = 3.0e-4
    """Adam learning rate."""
    lr_decay_updates: int = 0
    """0: a constant ``lr``; else it falls along a half cosine to ``lr / 20`` over this many updates and
    stays there (its own field, so a resumed run that raises ``updates`` keeps its schedule)."""
    rank_weight: float = 1.0
    """Weight of the within-state ranking loss (0: the reward regression alone)."""
    rank_loss: RankLoss = "pairwise"
    """'pairwise' (RankNet over pairs of a group's pushes), 'listwise' (ListNet: a softmax over them) or
    'best_margin' (a hinge: the best push's Q above each other's by their gain gap)."""
    still_weight: float = 1.0
    """Weight of the Huber term of pushes that moved nothing in the target's ROI (refused ones included);
    1: as any other push."""
    rank_margin: float = 0.02
    """Pairwise: pairs whose visibility gains differ by at most this (fraction) are not ranked."""
    rank_sharpness: float = 10.0
    """The Q scale of both ranking losses: in RankNet a Q gap of 0.1 gives odds of e to 1."""
    listwise_temperature: float = 0.05
    """Listwise: the gains' softmax temperature (fraction: 5 points of visibility gain is a factor e)."""
    augment_rotations: bool = True
    """Turn each group by a random k x 22.5 deg (maps and actions) before the update."""
    rotation_multiple: int = 1
    """The augmentation's k is drawn among the multiples of this: 1 (every 22.5 deg, interpolated), 4
    (quarter turns only, exact on the grid: with ``augment_mirrors``, the grid's D4)."""
    augment_mirrors: bool = False
    """Also mirror half the groups (``aer.learning.push_groups.mirror_batch``) before they are turned."""
    validate_every: int = 500
    """Updates between validations and checkpoints."""
    runs_root: Path = Path("runs")
    wandb: bool = True
    """Log to wandb (offline, into ``wandb_offline/``) besides the CSV metrics and ``curve.jsonl``."""
    resume: Path | None = None
    """A run folder to continue (its ``checkpoint.pt``)."""
    network: FCNConfig = field(default_factory=FCNConfig)

    def __post_init__(self):
        check(self.updates >= 1 and self.states_per_update >= 1, "updates", "updates and states_per_update must be >= 1")
        check(self.directions_per_state >= 0, "directions_per_state", f"must be >= 0, got {self.directions_per_state}")
        check(self.lr > 0 and self.rank_weight >= 0, "lr", "lr must be > 0 and rank_weight >= 0")
        check(self.lr_decay_updates >= 0, "lr_decay_updates", f"must be >= 0 (0: constant), got {self.lr_decay_updates}")
        check(self.rank_margin >= 0 and self.rank_sharpness > 0, "rank_margin", "rank_margin >= 0 and rank_sharpness > 0")
        check(self.rank_loss in ("pairwise", "listwise", "best_margin"), "rank_loss",
              f"must be 'pairwise', 'listwise' or 'best_margin', got {self.rank_loss!r}")
        check(0 <= self.still_weight <= 1, "still_weight", f"must be in [0, 1], got {self.still_weight}")
        check(self.listwise_temperature > 0, "listwise_temperature", f"must be > 0, got {self.listwise_temperature}")
        check(self.max_piles >= 0, "max_piles", f"must be >= 0, got {self.max_piles}")
        check(0 < self.max_visibility <= 1.01, "max_visibility", f"must be in (0, 1.01] (above 1: every group), got {self.max_visibility}")
        check(self.rotation_multiple in (1, 2, 4, 8), "rotation_multiple", f"must be 1, 2, 4 or 8, got {self.rotation_multiple}")
        check(self.validate_every >= 1, "validate_every", f"must be >= 1, got {self.validate_every}")
        check(self.targets in ("all", "own"), "targets", f"must be 'all' or 'own', got {self.targets!r}")
        check(self.grasp_term in ("curve", "none"), "grasp_term", f"must be 'curve' or 'none', got {self.grasp_term!r}")


def choose_directions(action: torch.Tensor, limit: int, rng: np.random.Generator) -> torch.Tensor:
    """(B, K) actions with all but ``limit`` randomly drawn directions of each row set to -1 (0: keep all)."""
    if limit == 0:
        return action
    out = action.clone()
    for b in range(len(action)):
        directions = np.unique((action[b][action[b] >= 0] // (ROI * ROI)).numpy())
        if len(directions) > limit:
            dropped = rng.choice(directions, len(directions) - limit, replace=False)
            out[b][torch.isin(action[b] // (ROI * ROI), torch.as_tensor(dropped)) & (action[b] >= 0)] = -1
    return out


def rank_metrics(net: PushFCN, dataset: PushDataset, cache: ObservationCache, groups: TensorDict, batch: int = 8) -> dict[str, float]:
    """:func:`ranking_summary` of ``net``'s Q over the executed pushes of each of ``groups`` (state groups,
    ``aer.learning.push_groups``)."""
    values, gains = [], []
    with torch.no_grad():
        for start in range(0, len(groups), batch):
            part = groups[start:start + batch]
            height, mask, *more = input_tensors(group_inputs(dataset, cache, part, net.input_keys[2:]))
            q = net.q_at(height, mask, torch.where(part["executed"], part["action"], -1), *more).numpy()
            for row in range(len(part)):
                executed = part["executed"][row].numpy()
                values.append(q[row][executed])
                gains.append(part["gain"][row].numpy()[executed])
    return ranking_summary(values, gains)


def ranking_summary(values: list[np.ndarray], gains: list[np.ndarray]) -> dict[str, float]:
    """Over the states with at least 3 executed pushes (per state: (K,) Q values and (K,) visibility gains,
    fractions): the mean within-state Spearman(Q, gain) and its standard error over the states, and the mean
    gain, in points, of each state's highest-Q push, of its mean push and of its best push."""
    kept = [(v, g) for v, g in zip(values, gains) if len(g) >= 3]
    rhos = [r for r in (_spearman(v, g) for v, g in kept) if np.isfinite(r)]
    return {"states": len(kept), "spearman": float(np.mean(rhos)), "spearman_se": _standard_error(rhos),
            "chosen_gain_pts": 100 * float(np.mean([g[np.argmax(v)] for v, g in kept])),
            "mean_gain_pts": 100 * float(np.mean([g.mean() for _, g in kept])), "best_gain_pts": 100 * float(np.mean([g.max() for _, g in kept]))}


def _standard_error(x: list[float]) -> float:
    """The standard error of the mean of ``x`` (nan below 2 values)."""
    return float(np.std(x, ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (ties share their mean rank); nan when either sample is constant."""
    from scipy.stats import spearmanr

    return float(spearmanr(x, y).statistic) if len(np.unique(x)) > 1 and len(np.unique(y)) > 1 else float("nan")


def load_groups(*folders: Path, grasp_term: GraspTerm = "curve") -> tuple[PushDataset, TensorDict]:
    """The push dataset of ``folders`` and all its state groups; ``grasp_term`` as ``PushDataset.examples``
    (validation needs none: it ranks by the visibility gain)."""
    dataset = PushDataset(*folders)
    return dataset, state_groups(dataset.examples(grasp_term=grasp_term))


def check_splits(train: PushDataset, validation: PushDataset) -> None:
    """Refuse a training dataset with non-training seeds or a validation dataset with non-validation seeds."""
    from aer import seeds

    for data, role in ((train, "training"), (validation, "validation")):
        wrong = [s for s in data.piles if seeds.range_of(s).role != role]
        if wrong:
            raise ConfigError(f"{', '.join(map(str, data.folders))} holds piles outside the {role} seeds (e.g. {wrong[0]}): pass a {role} push dataset")


def pretrain(config: PretrainConfig, progress: bool = True) -> Path:
    """Run (or resume) pre-training; returns the run folder (``model.pt``: the best on validation)."""
    from tqdm import tqdm

    train, groups = load_groups(config.dataset, *config.more_data, grasp_term=config.grasp_term)
    keep = (groups["visibility"] < config.max_visibility) & (groups["own"] | (config.targets == "all"))
    if config.max_piles:
        base = sorted(s for s, folder in train.folder_of.items() if folder == config.dataset)
        more = [s for s, folder in train.folder_of.items() if folder != config.dataset]
        keep &= torch.isin(groups["pile"], torch.as_tensor(base[: config.max_piles] + more))
    groups = groups[keep]
    validation, val_groups = load_groups(config.validation, grasp_term="none")
    val_groups = val_groups[val_groups["own"]]
    check_splits(train, validation)  # before the run folder is made: a wrong dataset leaves nothing behind
    run_dir = _open_run(config)
    cache = ObservationCache(config.cache_dir, train.episode)
    val_cache = ObservationCache(config.cache_dir, validation.episode)
    torch.manual_seed(config.seed)
    net = PushFCN(config.network)
    loss_module = GroupLoss(net, gamma=0.0, rank_weight=config.rank_weight, rank_loss=config.rank_loss, rank_margin=config.rank_margin,
                            rank_sharpness=config.rank_sharpness, listwise_temperature=config.listwise_temperature, still_weight=config.still_weight)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: lr_factor(step, config.lr_decay_updates))
    replay = group_replay(groups, run_dir / "groups", config.states_per_update, config.seed)
    update, best = 0, -np.inf
    if (run_dir / "checkpoint.pt").is_file():
        state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
        net.load_state_dict(state["net"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        replay.load_state_dict(state["replay"])
        update, best = state["update"], state["best"]
    loggers = make_loggers(config.wandb, run_dir)
    commit = code_version()  # each validation row names the code that made it
    parts = {"huber": float("nan"), "rank": float("nan"), "pairs": 0, "loss": float("nan")}  # the last fitted batch's
    start = time.time()
    bar = tqdm(total=config.updates, initial=update, desc="pretrain", unit="update", disable=not progress)
    while update < config.updates:
        net.train()
        rng = np.random.default_rng([config.seed, update])  # the augmentation's draws
        batch = replay.sample()
        maps = group_inputs(train, cache, batch, net.input_keys[2:])
        action = batch["action"]
        if config.augment_rotations:
            turns = rng.integers(0, 16 // config.rotation_multiple, len(batch)) * config.rotation_multiple
            if config.augment_mirrors:
                maps, action = mirror_batch(maps, action, torch.as_tensor(rng.random(len(batch)) < 0.5))
            maps, action = turn_batch(maps, action, torch.as_tensor(turns))
        if config.network.directions == "rotate":
            action = choose_directions(action, config.directions_per_state, rng)
        update += 1
        bar.update(1)
        if (action >= 0).any():  # else every push of the batch turned out of its ROI: nothing to fit
            losses = loss_module(group_transitions(maps, action, batch["reward"], net.input_keys), batch["gain"], batch["executed"], batch["moved"])
            optimizer.zero_grad()
            losses["loss"].backward()
            optimizer.step()
            parts = {"huber": losses["loss_td"].item(), "rank": losses["loss_rank"].item(), "pairs": int(losses["pairs"]), "loss": losses["loss"].item()}
            bar.set_postfix(loss=f"{parts['loss']:.3f}")
        scheduler.step()  # one step per update, fitted or not: the schedule is a function of the update count
        if update % config.validate_every == 0 or update == config.updates:
            net.eval()
            metrics = {"update": update, "wall_s": time.time() - start, "commit": commit, **parts, **rank_metrics(net, validation, val_cache, val_groups)}
            with (run_dir / "curve.jsonl").open("a") as f:
                f.write(json.dumps(metrics) + "\n")
            for logger in loggers:
                for key in ("spearman", "chosen_gain_pts", "mean_gain_pts", "best_gain_pts"):
                    logger.log_scalar(f"validation/{key}", metrics[key], step=update)
                for key in ("loss", "huber", "rank"):
                    logger.log_scalar(f"train/{key}", metrics[key], step=update)
            save_model(net, config.network, run_dir / "last.pt")
            if metrics["spearman"] > best:
                best = metrics["spearman"]
                save_model(net, config.network, run_dir / "model.pt")
            _save_checkpoint(run_dir, net, optimizer, scheduler, replay, update, best)
    bar.close()
    return run_dir


def lr_factor(update: int, decay_updates: int) -> float:
    """The learning rate at ``update`` as a fraction of ``lr``: 1 throughout when ``decay_updates`` is 0, else
    a half cosine from 1 down to 1/20 at ``decay_updates``, and 1/20 after."""
    if decay_updates == 0:
        return 1.0
    floor = 0.05
    return floor + (1 - floor) * 0.5 * (1 + np.cos(np.pi * min(update, decay_updates) / decay_updates))


def _save_checkpoint(run_dir: Path, net: PushFCN, optimizer: torch.optim.Optimizer, scheduler, replay, update: int, best: float) -> None:
    """The whole run's state: weights, optimiser and its learning-rate schedule, the group replay's sampler
    and generator, counters."""
    tmp = run_dir / "checkpoint.pt.tmp"
    torch.save({"net": net.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(), "replay": replay.state_dict(),
                "update": update, "best": best}, tmp)
    tmp.replace(run_dir / "checkpoint.pt")


def _open_run(config: PretrainConfig) -> Path:
    """A new run folder, or ``config.resume`` (``aer.rundir.open_run_dir``: only :data:`RESUMABLE_CHANGES`
    may differ), whose ``config.yaml`` then records this invocation's values (its ``updates``)."""
    from aer.rundir import open_run_dir

    run_dir = open_run_dir(config, RESUMABLE_CHANGES, needs="config.yaml")
    if config.resume is not None:
        dump_config(config, run_dir / "config.yaml")
    return run_dir
