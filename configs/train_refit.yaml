# Offline refit (fields: aer/learning/train_config.py:TrainConfig), read over configs/train.yaml: more DQN
# updates on a finished run's replay buffer before any collection, which follows only while fewer than
# total_transitions (2500) are stored. Starts from that run's model and transitions, which the command names:
#   python scripts/train.py --config configs/train.yaml configs/train_refit.yaml \
#       --replay-from runs/train__0__<time> --init-model runs/train__0__<time>/model.pt
# Everything else is configs/train.yaml's: the same buffer, loss, network and 6 validation scenes (a round
# after every 1000 updates). About 25 min on this 2-core machine.
name: refit
offline_updates: 3000
offline_checkpoint_every: 1000
