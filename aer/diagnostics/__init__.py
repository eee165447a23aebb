"""Diagnostics: the stage benchmark (benchmark, with what it times in stages, the timing in timing and the
VPG-style baseline in vpg_baseline), push-ranking studies (push_ranking), ranking fits (fit_ranking) and the
memory soak (soak)."""
