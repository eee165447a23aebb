# DQN training of the push FCN: TrainConfig's defaults (aer/learning/train_config.py), which this preset
# names and does not change; `--help` lists every field. About 3 h on one CPU core in the channels mode it ran in
# (DQN run 2); the rotate default costs more an update (scripts/benchmark.py's learning rows). Resumable: --resume RUN_DIR.
{}
