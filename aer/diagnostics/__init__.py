"""Diagnostics: stage benchmarks, push-ranking studies, ranking fits and the memory soak."""
