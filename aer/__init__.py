"""ae-reorient: the AE-Reorient method (perception, skills, TorchRL env, FCN policy, DQN, evaluation)."""
