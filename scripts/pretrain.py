"""Pre-train the push FCN on the push dataset (many labelled pushes per state); resumable.

    python scripts/pretrain.py --config configs/pretrain.yaml                          # channels mode
    python scripts/pretrain.py --config configs/pretrain.yaml --network.directions rotate --directions-per-state 4
    python scripts/pretrain.py --config configs/pretrain.yaml --resume runs/pretrain__0__<time>

Needs data/push_data (training) and data/push_data_val (validation: python scripts/collect_pushes.py
--config configs/collect_val.yaml). The loss, the data and the model selection: aer/learning/pretrain.py.
"""

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.learning.pretrain import PretrainConfig, pretrain

    print(pretrain(parse_cli(PretrainConfig, description=__doc__)))
