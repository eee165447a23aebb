"""What lifts the push FCN's ranking (studies/learner_levers/README.md)?

    python -m studies.learner_levers compare BASELINE_RUN OTHER_RUN ... [--out results/learned/levers.md]
    python -m studies.learner_levers curve RUN ... --out results/learned/data_curve.md   (the learning curve over data; also a .png)
    python -m studies.learner_levers ensemble MODEL ... [--views d4|identity] [--out studies/learner_levers/ensemble.md]   (test-time views and model averages)
    python -m studies.learner_levers distance [--out studies/learner_levers/distance.json]   (no learning: the closer push first)
    python -m studies.learner_levers blend MODEL [--out studies/learner_levers/distance_blend.json]   (Q beside the distance rule)
    python -m studies.learner_levers fit MODEL [TRAINED_PILES (500)] [--out studies/learner_levers/fit.json]   (also ranks validation)
    python -m studies.learner_levers smooth MODEL RADIUS_CELLS ... --out studies/learner_levers/smoothed   (the push after averaging
        Q over each start's neighbourhood, tried from each validation start: <out>_<radius>.md and .json as scripts/policy_push.py,
        <out>.md pairs each radius with the first)
"""

import json
import shlex
import sys
from pathlib import Path

from aer.preflight import require_repo_root

if __name__ == "__main__":
    require_repo_root()
    from studies.learner_levers.study import (
        data_curve,
        distance_blend,
        distance_ranking,
        ensemble_report,
        report,
        smoothed_push,
        smoothing_report,
        training_fit,
        view_q,
    )

    command, *args = sys.argv[1:]
    out = None
    if "--out" in args:
        i = args.index("--out")
        out, args = Path(args[i + 1]), args[:i] + args[i + 2:]
    if command == "compare":
        text = report([Path(a) for a in args], shlex.join(["python", "-m", "studies.learner_levers", *sys.argv[1:]]))
    elif command == "curve":
        text = data_curve([Path(a) for a in args], shlex.join(["python", "-m", "studies.learner_levers", *sys.argv[1:]]),
                          out or Path("results/learned/data_curve.md"))
        out = None  # data_curve wrote it, with its plot beside it
    elif command == "ensemble":
        views = "d4"
        if "--views" in args:
            i = args.index("--views")
            views, args = args[i + 1], args[:i] + args[i + 2:]
        models = [Path(a) for a in args]
        text = ensemble_report(models, view_q(models, views), shlex.join(["python", "-m", "studies.learner_levers", *sys.argv[1:]]))
    elif command == "distance":
        text = json.dumps({"rule": "Q = -(distance of the push's start cell to the seen target, cells)", **distance_ranking()}, indent=1)
    elif command == "blend":
        text = json.dumps({"model": args[0], "blend": "standardised Q + weight x standardised distance rule, per state",
                           "rows": distance_blend(Path(args[0]))}, indent=1)
    elif command == "fit":
        piles = int(args[1]) if len(args) > 1 else 500
        text = json.dumps({"model": args[0], "trained_piles": piles, **training_fit(Path(args[0]), trained_piles=piles)}, indent=1)
    elif command == "smooth":
        from aer.evaluation.policy_push import PolicyPushConfig, run, write_report
        from aer.learning.model_io import load_model

        net, radii, rows = load_model(Path(args[0])), [int(a) for a in args[1:]], {}
        made_by = shlex.join(["python", "-m", "studies.learner_levers", *sys.argv[1:]])
        out = out or Path("studies/learner_levers/smoothed")
        for radius in radii:
            config = PolicyPushConfig(model=Path(args[0]), out=out.with_name(f"{out.name}_{radius}"))
            rows[radius] = run(config, policy=smoothed_push(net, radius))
            write_report(config, rows[radius], made_by)
        text, out = smoothing_report(radii, rows, made_by), out.with_suffix(".md")
    else:
        raise SystemExit(f"unknown command {command!r}: blend, compare, curve, distance, ensemble, fit or smooth")
    if out is not None:
        out.write_text(text + ("\n" if not text.endswith("\n") else ""))
    print(text)
