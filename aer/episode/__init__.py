"""The exploration episode: perception, the action mask, reachability, the reward and the TorchRL env (one step = one push)."""
