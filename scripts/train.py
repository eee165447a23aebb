"""Train the push FCN by DQN (TorchRL); resumable, with checkpoints, CSV + offline wandb logs and Q-map images.

    python scripts/train.py --config configs/train.yaml                 # the committed run (~3 h, 2 cores)
    python scripts/train.py --config configs/train_debug.yaml           # a few transitions (smoke test)
    python scripts/train.py --config configs/train.yaml --resume runs/train__0__20261214-203000
    python scripts/train.py --config configs/train.yaml configs/train_refit.yaml \
        --replay-from runs/train__0__<time> --init-model runs/train__0__<time>/model.pt   # offline refit

Ctrl-C (SIGINT) or SIGTERM finishes the running episode, writes a checkpoint and exits; --resume continues.
"""

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.learning.train import run_from_cli
    from aer.learning.train_config import TrainConfig

    run_from_cli(parse_cli(TrainConfig, description=__doc__))
