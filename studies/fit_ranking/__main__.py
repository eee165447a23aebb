"""Can the FCN learn to rank pushes from this many pushes? Fit it to pushes' rewards, rank held-out piles.

    python -m studies.fit_ranking --train-reports studies/push_ranking/fresh/push_ranking_refit_3001*.json --out studies/fit_ranking/fit/same_state
    python -m studies.fit_ranking --train-run runs/train__0__<time> --train-transitions 510 --out studies/fit_ranking/fit/one_per_state

Fits Q(s, a) to each training push's own reward (several pushes per state from python -m studies.push_ranking
reports, or one per state from a training run's buffer), then ranks the executed pushes of --test-reports
as push_ranking.py --rescore does. Writes <out>.pt, <out>.md and <out>.json. The fit and its data:
studies/fit_ranking/study.py.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from studies.fit_ranking.study import FitConfig, main

    main(parse_cli(FitConfig, description=__doc__), command=shlex.join(["python", "-m", "studies.fit_ranking", *sys.argv[1:]]))
