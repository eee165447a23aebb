"""Learning the push policy: the FCN, the push policies, exploration, replay storage, DQN training and model files."""
