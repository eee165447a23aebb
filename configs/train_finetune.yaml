# Online DQN on top of the pre-trained FCN (issue 37, item 2; fields: aer/learning/train_config.py:TrainConfig),
# read over configs/train.yaml: the shipped model's weights start the online and target networks, and TorchRL's
# collector gathers pushes on training piles with little exploration (the model already ranks pushes). The
# discount is chosen on the validation push data, so run it at each candidate:
#   python scripts/train.py --config configs/train.yaml configs/train_finetune.yaml --gamma 0 --name finetune_g0
#   python scripts/train.py --config configs/train.yaml configs/train_finetune.yaml --gamma 0.5 --name finetune_g05
# and rank each run's model.pt on the validation push data (python -m studies.learner_levers fit MODEL) and
# try its own push there (python scripts/policy_push.py --model MODEL). About 30 min a run on one core.
name: finetune
init_model: results/learned/model.pt
total_transitions: 600
exploration:
  eps_start: 0.3
  anneal_transitions: 300
