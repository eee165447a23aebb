# Online DQN on top of the pre-trained FCN (issue 37, item 2; fields: aer/learning/train_config.py:TrainConfig),
# read over configs/train.yaml: the shipped model's weights start the online and target networks, and TorchRL's
# collector gathers pushes on training piles with little exploration (the model already ranks pushes). The
# discount is chosen on the validation push data, so run it at each candidate:
#   python scripts/train.py --config configs/train.yaml configs/train_finetune.yaml --gamma 0 --name finetune_g0
#   python scripts/train.py --config configs/train.yaml configs/train_finetune.yaml --gamma 0.5 --name finetune_g05
# and rank each run's model.pt on the validation push data (python -m studies.learner_levers fit MODEL) and
# try its own push there (python scripts/policy_push.py --model MODEL). One update per push: an update of the
# rotate-mode FCN (batch 8, the next states' best push over 16 rotations at gamma > 0) costs about 5-6 s of
# one core, so a run is about 40 min on one core.
name: finetune
init_model: results/learned/model.pt
total_transitions: 400
updates_per_transition: 1
exploration:
  eps_start: 0.3
  anneal_transitions: 200
