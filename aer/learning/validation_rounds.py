"""What training shows of the network while it learns: validation rounds and Q-map images.

A validation round runs greedy pushes of the online network on the ``validation_seeds`` scenes (in
:data:`aer.seeds.VALIDATION`) in an env of its own, so the training env's scene sequence is untouched.
"""

from __future__ import annotations

import numpy as np
import torch

from aer.episode.env import AEReorientEnv
from aer.learning.policies import learned_push
from aer.learning.trainer import Trainer


def validate(trainer: Trainer) -> dict[str, float]:
    """Greedy pushes on the validation scenes (exploration only): mean visibility gain per push and the
    share of scenes whose target was grasped."""
    env, net = AEReorientEnv(trainer.config.episode, seed=0), trainer.network
    gains, grasped = [], []
    try:
        for seed in trainer.config.validation_seeds:
            env.set_seed(seed)
            td = env.reset()
            start = float(td["visibility"])
            while not bool(td["done"]):
                td["action"] = torch.tensor(learned_push(net, td["height"], td["target_mask"], td["action_mask"]))
                td = env.step(td)["next"]
            gains.append((float(td["visibility"]) - start) / max(env.state.pushes, 1))
            grasped.append(float(env.state.end_reason in ("grasped", "grasped_without_pushing")))
    finally:
        env.close()
    return {"validation/visibility_gain_per_push": float(np.mean(gains)), "validation/grasp_success": float(np.mean(grasped))}


def write_qmap(trainer: Trainer) -> None:
    """Save the current observation's heightmap and best-direction Q map side by side as
    ``qmaps/qmap_<transition>.png`` (heights 0-0.2 m and Q min-max, viridis, +row up)."""
    import cv2

    state = trainer.env.state
    if state is None or not state.perception.target_seen:
        return
    td = trainer.env.observation()
    with torch.no_grad():
        q = trainer.network.q_maps(td["height"], td["target_mask"])[0]
    best = q.max(0).values.numpy()
    height = td["height"][0].numpy()
    images = [(np.clip(height / 0.2, 0, 1) * 255).astype(np.uint8), ((best - best.min()) / (np.ptp(best) + 1e-9) * 255).astype(np.uint8)]
    panel = np.concatenate([cv2.applyColorMap(im[::-1], cv2.COLORMAP_VIRIDIS) for im in images], 1)
    folder = trainer.run_dir / "qmaps"
    folder.mkdir(exist_ok=True)
    cv2.imwrite(str(folder / f"qmap_{trainer.transitions:06d}.png"), panel)
