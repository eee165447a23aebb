"""The stage benchmark (``scripts/benchmark.py`` -> ``results/benchmarks.md``): the suite and its report
(suite), what it times (stages), the timing and memory measures (timing), the VPG-style DenseNet baseline
(vpg_baseline) and the branching collector's rates (collector_rate)."""
