"""Time every stage on this machine and write results/benchmarks.md (+ .json).

    python scripts/benchmark.py                 # all sections
    python scripts/benchmark.py --repeats 50

The VPG-style DenseNet-121 baseline needs torchvision (pip install -e .[benchmark]); without it its rows are
left out, with a note. What is timed: aer/benchmark/stages.py.
"""

import sys

from aer.preflight import preflight, require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.benchmark.suite import BenchmarkConfig, run_benchmark
    from aer.config import parse_cli

    config = parse_cli(BenchmarkConfig, description=__doc__)
    preflight()
    run_benchmark(config, "python scripts/benchmark.py " + " ".join(sys.argv[1:]))
    print(config.out.read_text())
