"""Can the FCN learn to rank pushes from this many pushes? Fit it to pushes' rewards, rank held-out piles.

    python scripts/fit_ranking.py --train-reports results/diagnostics/fresh/push_ranking_refit_3001*.json --out results/diagnostics/fit/same_state
    python scripts/fit_ranking.py --train-run runs/train__0__<time> --train-transitions 510 --out results/diagnostics/fit/one_per_state

Fits Q(s, a) to each training push's own reward (several pushes per state from scripts/push_ranking.py
reports, or one per state from a training run's buffer), then ranks the executed pushes of --test-reports
as push_ranking.py --rescore does. Writes <out>.pt, <out>.md and <out>.json. The fit and its data:
aer/diagnostics/fit_ranking.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from aer.diagnostics.fit_ranking import FitConfig, main

    main(parse_cli(FitConfig, description=__doc__), command=shlex.join(["python", "scripts/fit_ranking.py", *sys.argv[1:]]))
