"""The push dataset as a learner sees it: examples, regenerated observations and TensorDict batches.

``PushDataset(folder, *more)`` reads every pile record of collected folders (``aer.pushdata.collect``).
``examples()`` relabels every push for every object (``aer.pushdata.labels``). Observations are not
stored: :class:`ObservationCache` regenerates each decision point's heightmaps from its stored state
(the pile rebuilt from its scene file, the state restored exactly, one top-camera render) into a local
cache folder, once. ``batch(indices, cache)`` gives (B,) transitions in the env's layout
(``aer.episode.env``: ``height``, ``target_mask``, ``action_mask``, ``visibility``, ``action``, and under
``next`` the reward and done flags), ready for ``aer.learning.replay.compact`` and the TorchRL replay
buffer. They are one-step labels: ``next/done`` is True and the next observation is zeros (a learner
that bootstraps regenerates ``push_state`` rows instead).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from aer.episode.branching import visibilities
from aer.episode.config import EpisodeConfig
from aer.episode.perception import Perceiver
from aer.geometry import GRID, RoiWindow
from aer.pushdata.labels import GraspCurve, GraspTerm, grasp_attempts, pile_examples
from aer.pushdata.store import PileRecord, load_pile
from aer.vision.heightmap import CameraFrame, make_heightmaps

REGENERATES = ("task", "perception", "push")
"""The parts of ``EpisodeConfig`` that make a decision point's observation and its pushes' outcomes."""


class PushDataset:
    """Every pile record of one or more dataset folders (``piles/*.npz``), by seed: e.g. the branching push
    data and its on-policy piles (``configs/collect_on_policy.yaml``), which must share what regenerates their
    observations (:data:`REGENERATES`)."""

    def __init__(self, folder: str | Path, *more: str | Path):
        self.folders = tuple(Path(f) for f in (folder, *more))
        self.piles: dict[int, PileRecord] = {}
        self.folder_of: dict[int, Path] = {}
        """Each pile's folder, by seed."""
        for path in sorted(p for f in self.folders for p in (f / "piles").glob("*.npz")):
            seed = int(path.stem)
            if seed in self.piles:
                raise ValueError(f"pile {seed} is in both {self.folder_of[seed]} and {path.parent.parent}: give folders of distinct seeds")
            self.piles[seed], self.folder_of[seed] = load_pile(path), path.parent.parent
        for f in self.folders:
            if f not in self.folder_of.values():
                raise FileNotFoundError(f"no pile records in {f / 'piles'}: collect some with scripts/collect_pushes.py")
        self.piles = dict(sorted(self.piles.items()))

    @property
    def episode(self) -> EpisodeConfig:
        """The episode config the piles were collected with (``manifest.json``'s; what regenerates them): the
        first folder's, whose scenes, perception and pushes (:data:`REGENERATES`) every folder must share (the
        chain after the grasp may have changed between collections)."""
        from aer.config import from_dict
        from aer.pushdata.collect import CollectConfig

        episodes = []
        for folder in self.folders:
            path = folder / "manifest.json"
            if not path.is_file():
                raise FileNotFoundError(f"no {path}: scripts/collect_pushes.py writes it after each run")
            episodes.append(from_dict(CollectConfig, json.loads(path.read_text())["config"], source=str(path)).episode)
        for part in REGENERATES:
            if any(getattr(e, part) != getattr(episodes[0], part) for e in episodes):
                raise ValueError(f"{', '.join(map(str, self.folders))} were collected with different episode.{part} configs: "
                                 "their observations differ, so train on one kind at a time")
        return episodes[0]

    def grasp_curve(self) -> GraspCurve:
        """The visibility-to-grasp-success curve fitted to every real grasp attempt of the dataset."""
        parts = [grasp_attempts(r) for r in self.piles.values()]
        return GraspCurve.fit(np.concatenate([v for v, _ in parts]), np.concatenate([s for _, s in parts]))

    def examples(self, change_cells: int = EpisodeConfig.change_cells, grasp_term: GraspTerm = "curve") -> dict[str, np.ndarray]:
        """Every (state, push, target) example of the dataset: :func:`aer.pushdata.labels.pile_examples`'s
        arrays plus ``pile`` (the seed), concatenated over piles in seed order."""
        curve = self.grasp_curve() if grasp_term == "curve" else None
        parts = []
        for seed, record in self.piles.items():
            part = pile_examples(record, change_cells, grasp_term, curve)
            parts.append({**part, "pile": np.full(len(part["action"]), seed, np.int64)})
        return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}

    def batch(self, examples: dict[str, np.ndarray], indices: np.ndarray, cache: ObservationCache) -> TensorDict:
        """(B,) transitions of ``examples[indices]`` in the env's layout (see the module docstring)."""
        rows = []
        for i in np.asarray(indices).reshape(-1):
            seed, d, t = int(examples["pile"][i]), int(examples["decision"][i]), int(examples["target"][i])
            rows.append(cache.observation(self.piles[seed], seed, d, t))
        obs = {key: torch.stack([r[key] for r in rows]) for key in rows[0]}
        b = len(rows)
        take = lambda key, dtype: torch.as_tensor(examples[key][np.asarray(indices).reshape(-1)], dtype=dtype)  # noqa: E731
        done = torch.ones(b, 1, dtype=torch.bool)
        return TensorDict({
            **obs, "action": take("action", torch.int64),
            "next": {**{k: torch.zeros_like(v) for k, v in obs.items()}, "reward": take("reward", torch.float32)[:, None],
                     "done": done, "terminated": done.clone(), "truncated": torch.zeros(b, 1, dtype=torch.bool)},
        }, batch_size=[b])


class ObservationCache:
    """Heightmaps of every decision point, regenerated from the stored states into ``cache_dir``
    (``<seed>.npz``: ``height`` (D, 448, 448) float32 metres, ``top`` (D, 448, 448) int8 index of the object
    whose point is top-most in each cell, -1 for none); ``env`` renders (an ``AEReorientEnv`` built with the
    dataset's episode config) and is needed only for piles not cached yet."""

    def __init__(self, cache_dir: str | Path, episode: EpisodeConfig, env=None):
        self.dir, self.env, self.episode = Path(cache_dir), env, episode
        self.perceiver = Perceiver(episode.perception, episode.push)
        self._loaded: dict[int, dict[str, np.ndarray]] = {}

    def maps(self, record: PileRecord, seed: int) -> dict[str, np.ndarray]:
        """The pile's cached ``height`` and ``top`` arrays (regenerated first if not cached)."""
        if seed not in self._loaded:
            path = self.dir / f"{seed}.npz"
            if not path.is_file():
                self.dir.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")  # renamed into place: a reader never sees half a file
                np.savez_compressed(tmp, **regenerate(self._env(), record, record.arrays["decision_state"]))
                tmp.replace(path)
            with np.load(path) as data:
                self._loaded[seed] = {k: data[k] for k in data.files}
        return self._loaded[seed]

    def observation(self, record: PileRecord, seed: int, decision: int, target: int) -> dict[str, torch.Tensor]:
        """The env's observation keys at decision point ``decision`` with object ``target`` as the target."""
        maps = self.maps(record, seed)
        height, mask = maps["height"][decision], maps["top"][decision] == target
        row0, col0 = record.arrays["decision_windows"][decision, target]
        if row0 < 0:
            raise ValueError(f"object {target} is out of sight at decision {decision} of pile {seed}: it labels nothing")
        window = RoiWindow(int(row0), int(col0))
        actions = self.perceiver.action_mask(height, mask, window)
        visibility = visibilities(record.arrays["decision_visible"][decision], record.arrays["decision_alone"][decision])[target]
        return {
            "height": torch.from_numpy(np.ascontiguousarray(window.crop(height)))[None],
            "target_mask": torch.from_numpy(np.ascontiguousarray(window.crop(mask)).astype(np.float32))[None],
            "action_mask": torch.from_numpy(np.ascontiguousarray(actions.reshape(-1))),
            "visibility": torch.tensor([visibility], dtype=torch.float32),
        }

    def _env(self):
        if self.env is None:
            from aer.episode.env import AEReorientEnv

            self.env = AEReorientEnv(self.episode)
        return self.env


def regenerate(env, record: PileRecord, states: np.ndarray) -> dict[str, np.ndarray]:
    """Rebuild ``record``'s pile in ``env`` and render each of ``states`` (K, S) flat states: ``height``
    (K, 448, 448) float32 metres and ``top`` (K, 448, 448) int8 object indices (-1: no object on top)."""
    from aer_tasks.physx_state import restore_state

    task = env.task
    task.reset(options={"scene": record.meta["scene"]})
    heights, tops = np.zeros((len(states), GRID, GRID), np.float32), np.full((len(states), GRID, GRID), -1, np.int8)
    for k, flat in enumerate(states):
        restore_state(task, record.state_dict(flat))
        maps = make_heightmaps(CameraFrame.capture(task))
        heights[k] = maps.height
        for i, obj in enumerate(task.objects):
            tops[k][maps.mask_of(int(obj._objs[0].per_scene_id))] = i
    return {"height": heights, "top": tops}

