"""Where one exact branch's time goes, by what runs it: one benchmark pile in this fresh process with every
``Brancher.try_push`` under cProfile (run by path: ``python studies/branch_cost/floor.py SEED OUT.json``).

A branch is exact when it runs the env's own PhysX steps and takes the env's own pictures: those two are
its floor at unchanged labels. cProfile's exclusive times (``tottime``) are summed by what runs them:

- ``physics``: PhysX's own step (:data:`PHYSICS`);
- ``render``: SAPIEN's pictures, their read-back and render-pose sync (:data:`RENDER`);
- ``planning``: mplib (its Python and its C++ planner, IK and collision checks) and toppra (:data:`PLANNING`);
- ``rest``: everything else (the controller, ManiSkill, the perception's NumPy and OpenCV, Python).

Writes ``OUT.json``: the seconds per class summed over the pile's branches (and the calls of physics and
render), the branch count, the branches' wall time under the profiler, and the 15 entries that took
longest with their calls, to check the classes.
cProfile's own cost falls on ``rest`` (a call's bookkeeping): the first three classes are few long calls.
"""

import cProfile
import json
import pstats
import sys

PHYSICS = ("sapien.pysapien.step",)
"""pstats names of PhysX's step (SAPIEN's binding names it ``<built-in method sapien.pysapien.step>``)."""
RENDER = ("take_picture", "get_picture", "update_render")
PLANNING = ("/mplib/", "mplib.", "/toppra/")
"""mplib's Python and C++ (OMPL, IK, collision checks) and toppra, which time-parameterises its paths."""


def classify(filename: str, name: str) -> str:
    """The class of one pstats entry (``filename``, function ``name``)."""
    if any(key in name for key in PHYSICS):
        return "physics"
    if any(key in name for key in RENDER):
        return "render"
    if any(key in filename or key in name for key in PLANNING):
        return "planning"
    return "rest"


def main(seed: int, out: str) -> None:
    from aer.episode import branching
    from aer.episode.env import AEReorientEnv
    from aer.pushdata.collect import CollectConfig, collect_pile

    profiler, branches = cProfile.Profile(), 0
    original = branching.Brancher.try_push

    def profiled(self, *args, **kwargs):
        nonlocal branches
        profiler.enable()
        try:
            return original(self, *args, **kwargs)
        finally:
            profiler.disable()
            branches += 1

    branching.Brancher.try_push = profiled
    config = CollectConfig()
    env = AEReorientEnv(config.episode, seed=seed)
    record = collect_pile(env, config, seed)
    env.close()
    stats = pstats.Stats(profiler).stats  # {(file, line, name): (calls, primitive calls, tottime, cumtime, callers)}
    seconds, calls = dict.fromkeys(("physics", "render", "planning", "rest"), 0.0), dict.fromkeys(("physics", "render"), 0)
    for (filename, _, name), (count, _, tottime, _, _) in stats.items():
        kind = classify(filename, name)
        seconds[kind] += tottime
        if kind in calls:
            calls[kind] += count
    longest = sorted(((v[2], v[0], f"{k[0]}:{k[2]}") for k, v in stats.items()), reverse=True)[:15]
    with open(out, "w") as f:
        json.dump({"seed": seed, "branches": branches, "seconds": seconds, "calls": calls,
                   "profiled_wall_s": float(record.arrays["push_wall_s"].sum()),
                   "longest": [{"s": round(s, 3), "calls": n, "entry": e, "class": classify(*e.rsplit(":", 1))} for s, n, e in longest]}, f, indent=1)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
