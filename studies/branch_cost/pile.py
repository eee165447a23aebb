"""One benchmark pile of the branching collector in this fresh process, with whichever checkout is on
``PYTHONPATH`` (run by path: ``PYTHONPATH=<worktree> python studies/branch_cost/pile.py SEED OUT.npz``).
Writes the pile record's arrays to ``OUT.npz`` and its meta to ``OUT.json``. Uses only what the compared
commits share (``CollectConfig``, ``AEReorientEnv``, ``collect_pile``)."""

import json
import sys

import numpy as np

from aer.episode.env import AEReorientEnv
from aer.pushdata.collect import CollectConfig, collect_pile

if __name__ == "__main__":
    seed, out = int(sys.argv[1]), sys.argv[2]
    config = CollectConfig()
    env = AEReorientEnv(config.episode, seed=seed)
    record = collect_pile(env, config, seed)
    env.close()
    np.savez(out, **record.arrays)
    with open(out.removesuffix(".npz") + ".json", "w") as f:
        json.dump(record.meta, f)
