"""How well can any policy that sees the heightmap rank pushes (studies/observation_ceiling/study.py)?

    python -m studies.observation_ceiling              # 30 validation start states, about 30 minutes on one core
    python -m studies.observation_ceiling --piles 4    # a first look

Appends studies/observation_ceiling/states.jsonl (resumable) and writes studies/observation_ceiling/report.md.
"""

import shlex
import sys

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from studies.observation_ceiling.study import ObservationCeilingConfig, run

    print(run(parse_cli(ObservationCeilingConfig, description=__doc__), command=shlex.join(["python", "-m", "studies.observation_ceiling", *sys.argv[1:]])))
