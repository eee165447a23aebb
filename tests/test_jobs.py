"""The Ray backend (aer.jobs): a real two-node Ray cluster on loopback (``ray start --node-ip-address
127.0.0.1``: a head and a worker node, one CPU each, no dashboard) evaluates episodes and collects piles with the same records as the local
backend, wall times aside; with the worker node stopped mid-run every record is still there, once."""

import json
import threading
import time

import numpy as np
import pytest

from aer.benchmark.loopback import LoopbackCluster
from aer.evaluation.runner import EvalConfig, evaluate
from aer.jobs import BackendConfig
from tests.evaluation.test_runner import short_episode

pytestmark = [pytest.mark.render, pytest.mark.slow]
WALL = ("planning_time_s", "lookahead_wall_s", "lookahead_wall_s_per_decision")
"""Record fields that measure wall time (they differ run to run)."""


@pytest.fixture
def cluster():
    with LoopbackCluster(workers=1) as nodes:
        yield nodes


def _records(path) -> list[dict]:
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    return sorted(({k: v for k, v in r.items() if k not in WALL} for r in rows), key=lambda r: r["episode"])


def test_ray_evaluation_with_its_worker_node_stopped_mid_run_gives_the_local_records_once(cluster, tmp_path):
    nodes = cluster
    config = dict(method="random", scenes="random", episodes=4, episode=short_episode(), intermediate_release=False)
    local = evaluate(EvalConfig(**config, workers=2, out_dir=tmp_path / "local"), progress=False)
    path = EvalConfig(**config, out_dir=tmp_path / "ray").jsonl_path

    recorded_at_stop = []

    def stop_worker_after_the_first_record():
        deadline = time.time() + 600
        while time.time() < deadline and not (path.is_file() and path.read_text().strip()):
            time.sleep(0.2)
        recorded_at_stop.append(len(path.read_text().splitlines()))
        nodes.stop(nodes.workers[0])

    stopper = threading.Thread(target=stop_worker_after_the_first_record)
    stopper.start()
    evaluate(EvalConfig(**config, backend=BackendConfig(kind="ray", address=nodes.address), out_dir=tmp_path / "ray"), progress=False)
    stopper.join()
    assert recorded_at_stop[0] < 4  # the node died with episodes still to run
    assert [r["episode"] for r in _records(path)] == [0, 1, 2, 3]  # each once
    assert _records(path) == _records(local)


def test_ray_collection_gives_the_local_piles(cluster, tmp_path):
    from aer.pushdata.collect import CollectConfig, collect
    from aer.pushdata.store import load_pile, pile_path

    nodes = cluster
    episode = short_episode()
    config = dict(first_seed=600000, piles=2, decisions_per_pile=1, pushes_per_decision=3, episode=episode)
    collect(CollectConfig(**config, out_dir=str(tmp_path / "local")), progress=False)
    collect(CollectConfig(**config, out_dir=str(tmp_path / "ray"), backend=BackendConfig(kind="ray", address=nodes.address)), progress=False)
    for seed in (600000, 600001):
        a, b = (load_pile(pile_path(tmp_path / run, seed)) for run in ("local", "ray"))
        wall = ("wall_s", "started", "finished")
        assert {k: v for k, v in a.meta.items() if k not in wall} == {k: v for k, v in b.meta.items() if k not in wall}
        for name in a.arrays:
            if name not in ("push_wall_s", "push_timing_s"):
                assert np.array_equal(a.arrays[name], b.arrays[name]), name


def test_a_wrong_cluster_address_is_refused_naming_the_fix(tmp_path):
    from aer.config import ConfigError

    config = EvalConfig(method="none", episodes=1, episode=short_episode(), out_dir=tmp_path, backend=BackendConfig(kind="ray", address="127.0.0.1:1"))
    with pytest.raises(ConfigError, match="no Ray cluster at '127.0.0.1:1'.*ray start --head"):
        evaluate(config, progress=False)
    assert not config.jsonl_path.is_file() or not config.jsonl_path.read_text()


def test_a_node_with_other_code_refuses_its_task_naming_itself_and_the_fix():
    from aer.jobs import NodeMismatch, _on_node, node_fingerprint

    driver = {**node_fingerprint("proxy"), "commit": "0000000"}
    with pytest.raises(NodeMismatch, match=r"has commit .* where the driver has 0000000: check out the driver's commit"):
        _on_node("aer.evaluation.runner", {}, 60.0, driver, "proxy")
