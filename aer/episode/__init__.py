"""The exploration episode: its settings, perception, the action mask, reachability, the reward, the per-episode state and the TorchRL env (one step = one push)."""
