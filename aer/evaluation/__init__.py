"""Evaluation: whole episodes run per method in fresh processes, Table 1 and its figures, training curves, video, the demo."""
