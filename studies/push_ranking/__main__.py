"""Does the FCN rank pushes? Several pushes from the same start state, their real visibility gains, and Q.

    python -m studies.push_ranking --model results/learned/model.pt     # 30 validation piles, about 13 min
    python -m studies.push_ranking --model OTHER.pt --rescore studies/push_ranking/push_ranking_refit.json [MORE.json ...] --out ...

Writes <out>.json (every push: kind, action, Q, gain, reward, planner status) and <out>.md (gains per kind,
their spread, the rank correlation of Q with the gain). --rescore ranks the executed pushes of earlier
reports again with another model, without pushing. What is measured: studies/push_ranking/study.py.
"""

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from aer.config import parse_cli
    from studies.push_ranking.study import RankingConfig, main

    main(parse_cli(RankingConfig, description=__doc__))
