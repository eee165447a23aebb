# DQN training of the push FCN: TrainConfig's defaults (aer/learning/train_config.py), which this preset
# names and does not change; `--help` lists every field. About 3 h on one CPU core (resumable: --resume RUN_DIR).
{}
