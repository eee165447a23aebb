"""Learning the push policy: the FCN, the push policies, exploration, replay storage, DQN training, checkpoints and model files."""
