"""Train the push FCN by DQN (TorchRL); resumable, with checkpoints, CSV + offline wandb logs and Q-map images.

    python scripts/train.py --config configs/train.yaml                 # the committed run (~3 h, 2 cores)
    python scripts/train.py --config configs/train_debug.yaml           # a few transitions (smoke test)
    python scripts/train.py --config configs/train.yaml --resume runs/train__0__20261214-203000

Ctrl-C (SIGINT) or SIGTERM finishes the running episode, writes a checkpoint and exits; --resume continues.
"""

from aer.config import parse_cli
from aer.learning.train import TrainConfig, run_from_cli

if __name__ == "__main__":
    run_from_cli(parse_cli(TrainConfig, description=__doc__))
