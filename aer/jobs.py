"""Jobs in fresh processes, on this machine or on a Ray cluster: what evaluation (one job per episode) and
push collection (one per pile) run.

A job is a JSON dict handed to ``python -m <module> '<json>'`` in a fresh process (the CPU sim is
reproducible per fresh process); the module prints its result last, as one line
``AER-RESULT <json>`` (:func:`print_result`). :func:`run_jobs` yields each job's :class:`JobResult` as it
ends, in the order they end; the caller (the driver) alone writes the outputs.

Backends (:class:`BackendConfig`):

- ``local`` (the default, no Ray server): ``workers`` processes at a time on this machine.
- ``ray``: one Ray task per job, each starting the same fresh process on whichever node runs it, with
  ``address`` an existing cluster's (``ray start --head`` on one machine, ``ray start --address <head>:6379``
  on the others; ``auto`` finds the local one) or empty to start Ray on this machine alone. A task whose
  worker or node dies is run again elsewhere (``retries``); a job lost beyond that is reported, not
  written, so a rerun runs it. Each task first checks that its node runs the driver's commit and sees the
  same assets (:func:`node_fingerprint`); a node that differs stops the run, naming it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

from aer.config import ConfigError, check

_EXCEPTION_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Exit|Interrupt|Fault)\b.*|^Fatal Python error:.*")
"""A traceback's last line (``ValueError: ...``, ``aer_tasks.config_checks.ConfigError: ...``) or the
interpreter's own fatal error line (a segfault in the simulator or planner)."""
RESULT_PREFIX = "AER-RESULT "
"""Marks the result line a job's process prints last (libraries may print to stdout before it)."""


@dataclass(frozen=True)
class BackendConfig:
    """Where the jobs run."""

    kind: Literal["local", "ray"] = "local"
    """'local' (processes on this machine) or 'ray' (tasks on a Ray cluster)."""
    address: str = ""
    """With 'ray': the cluster's address ('host:6379', or 'auto' for the one this machine belongs to); empty
    starts Ray on this machine for this run alone."""
    retries: int = 3
    """With 'ray': times a task whose worker process or node died is run again."""

    def __post_init__(self):
        check(self.kind in ("local", "ray"), "backend.kind", f"must be 'local' or 'ray', got {self.kind!r}")
        check(self.retries >= 0, "backend.retries", f"must be >= 0, got {self.retries}")


@dataclass(frozen=True)
class JobResult:
    """How one job ended."""

    job: dict
    result: dict | None
    """What the job printed (None when it failed)."""
    error: str
    """Why it failed ('' when it did not): the process's exit code or signal and its last error line, or a
    timeout."""
    stderr: str
    """The tail of the process's stderr (for a log)."""
    node: str
    """The host that ran it (on Ray, with the start of the Ray node's id: one host may hold several nodes)."""
    lost: bool = False
    """The job never ended on any node (Ray gave up after ``retries``): it has no outcome to record."""


def print_result(result: dict) -> None:
    """A job module's last line: its result for :func:`run_jobs`."""
    print(RESULT_PREFIX + json.dumps(result), flush=True)


def node_fingerprint(asset_set: str) -> dict[str, str]:
    """What must agree between the driver and every node: the commit of the code (``aer.rundir.code_version``)
    and, for the YCB asset set, a hash of the names and sizes of the YCB files ManiSkill will load; and the
    host, to name a node that differs."""
    import hashlib

    from aer.rundir import code_version

    assets = asset_set
    if asset_set == "ycb":
        from aer_tasks.objects import DEFAULT_MODEL_IDS
        from aer_tasks.system_checks import YCB_DIR, find_asset_dir

        root = find_asset_dir(DEFAULT_MODEL_IDS)
        if root is None:
            assets = "missing"
        else:
            files = sorted(p for m in DEFAULT_MODEL_IDS for p in (root / YCB_DIR / "models" / m).rglob("*") if p.is_file())
            listing = "\n".join(f"{p.relative_to(root)} {p.stat().st_size}" for p in files)
            assets = hashlib.sha256(listing.encode()).hexdigest()[:16]
    return {"commit": code_version(), "assets": assets, "host": os.uname().nodename}


def run_jobs(module: str, jobs: list[dict], *, workers: int, backend: BackendConfig, timeout_s: float, asset_set: str,
             env: dict[str, str] | None = None, progress: str = "") -> Iterator[JobResult]:
    """Run each of ``jobs`` as ``python -m module`` in a fresh process and yield its :class:`JobResult` as it
    ends; ``workers`` at a time (local) or as many as the cluster has CPUs (ray). ``progress``: a tqdm label
    (empty: no bar); with Ray the bar shows the jobs done per node and each node's jobs a minute. Raises :class:`ConfigError` before the
    first job when the Ray cluster cannot be reached or has no free CPU, and when a node's code or assets
    differ from the driver's."""
    from tqdm import tqdm

    bar = tqdm(total=len(jobs), desc=progress, unit="job", disable=not progress)
    per_node: Counter = Counter()
    start = time.perf_counter()
    source = _local_jobs(module, jobs, workers, timeout_s, env) if backend.kind == "local" else _ray_jobs(module, jobs, backend, timeout_s, asset_set)
    try:
        for done in source:
            per_node[done.node] += 1
            bar.update(1)
            if backend.kind == "ray":
                minutes = max(time.perf_counter() - start, 1e-9) / 60
                bar.set_postfix_str(", ".join(f"{node}: {n} ({n / minutes:.1f}/min)" for node, n in sorted(per_node.items())))
            yield done
    finally:
        bar.close()


def run_process(module: str, job: dict, timeout_s: float, env: dict[str, str] | None = None) -> JobResult:
    """One job in a fresh ``python -m module`` process on this machine."""
    from aer.preflight import REPO_ROOT

    node = os.uname().nodename
    try:  # in the checkout, as the scripts run: a job's relative paths (configs/, results/, tasks/scenes/) resolve the same on every node
        done = subprocess.run([sys.executable, "-m", module, json.dumps(job)], capture_output=True, text=True, timeout=timeout_s, env=env, cwd=REPO_ROOT)
    except subprocess.TimeoutExpired:
        return JobResult(job, None, f"timeout: the job ran past {timeout_s} s", "", node)
    lines = done.stdout.strip().splitlines()
    if done.returncode == 0 and lines and lines[-1].startswith(RESULT_PREFIX):
        return JobResult(job, json.loads(lines[-1][len(RESULT_PREFIX):]), "", done.stderr[-4000:], node)
    how = f"signal {-done.returncode}" if done.returncode < 0 else f"exit code {done.returncode}"
    cause = worker_cause(done.stderr)
    return JobResult(job, None, f"worker process failed ({how})" + (f": {cause}" if cause else ""), done.stderr[-4000:], node)


def worker_environment(workers: int, cores: int | None = None) -> dict[str, str]:
    """This process's environment with the CPU renderer's and the math libraries' threads shared out among
    ``workers`` job processes on ``cores`` cores (this machine's when None): ``LP_NUM_THREADS`` and
    ``OMP_NUM_THREADS`` = cores // workers, at least 1. Each process otherwise takes every core: with 2
    workers on 2 cores that cost 16 % of the pushes a minute (70 vs 83 on the same 8 piles). The threads change
    no render or sim result."""
    from aer.preflight import cpu_count

    threads = str(max(1, (cpu_count() if cores is None else cores) // workers))
    return {**os.environ, "LP_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}


def worker_cause(stderr: str, limit: int = 300) -> str:
    """The last exception (or fatal error) line of a dead worker's ``stderr``, else its last non-empty
    line, cut to ``limit`` characters; '' when stderr is empty."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    if not lines:
        return ""
    unindented = [line for line in stderr.splitlines() if line.strip() and not line[0].isspace()]
    cause = next((line for line in reversed(unindented) if _EXCEPTION_LINE.match(line)), lines[-1])
    return cause.strip()[:limit]


def _local_jobs(module: str, jobs: list[dict], workers: int, timeout_s: float, env: dict[str, str] | None) -> Iterator[JobResult]:
    from concurrent.futures import ThreadPoolExecutor, as_completed

    with ThreadPoolExecutor(workers) as threads:
        for future in as_completed([threads.submit(run_process, module, job, timeout_s, env) for job in jobs]):
            yield future.result()


class NodeMismatch(RuntimeError):
    """A node runs other code or sees other assets than the driver (not retried: it would fail again)."""


def _on_node(module: str, job: dict, timeout_s: float, expected: dict[str, str], asset_set: str) -> JobResult:
    """A Ray task's body: check the node against the driver, then run the job in a fresh process there."""
    import ray

    mine = node_fingerprint(asset_set)
    differ = [key for key in ("commit", "assets") if mine[key] != expected[key]]
    if differ:
        raise NodeMismatch(f"node {mine['host']} has {', '.join(f'{k} {mine[k]}' for k in differ)} where the driver has "
                           f"{', '.join(expected[k] for k in differ)}: check out the driver's commit (and the same assets) on every node")
    done = run_process(module, job, timeout_s, env=worker_environment(1, cores=1))  # the task's one CPU, not every core of the node
    return dataclasses.replace(done, node=f"{done.node}/{ray.get_runtime_context().get_node_id()[:6]}")


def _ray_jobs(module: str, jobs: list[dict], backend: BackendConfig, timeout_s: float, asset_set: str) -> Iterator[JobResult]:
    import ray

    _connect(backend)
    expected = node_fingerprint(asset_set)
    task = ray.remote(num_cpus=1, max_retries=backend.retries, retry_exceptions=False)(_on_node)
    pending = {task.remote(module, job, timeout_s, expected, asset_set): job for job in jobs}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            job = pending.pop(ready[0])
            try:
                yield ray.get(ready[0])
            except ray.exceptions.RayTaskError as error:
                if isinstance(error.cause, NodeMismatch):
                    raise ConfigError(str(error.cause)) from None
                raise
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError, ray.exceptions.TaskUnschedulableError,
                    ray.exceptions.RaySystemError) as error:
                yield JobResult(job, None, f"lost: {type(error).__name__} after {backend.retries} retries", "", "lost", lost=True)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        ray.shutdown()


def _connect(backend: BackendConfig) -> None:
    """``ray.init`` at ``backend.address`` (empty: a Ray instance of this machine for this run), or a
    :class:`ConfigError` naming the fix; also when the cluster has no free CPU."""
    import socket

    import ray

    fix = ("start one with `ray start --head` on the head node and `ray start --address <head>:6379` on the others, pass "
           "--backend.address <head>:6379, or leave it empty to run on this machine")
    if backend.address not in ("", "auto"):  # ray.init would retry an unreachable address for minutes
        host, _, port = backend.address.rpartition(":")
        try:
            socket.create_connection((host, int(port)), timeout=10).close()
        except (OSError, ValueError) as error:
            raise ConfigError(f"no Ray cluster at {backend.address!r} ({error}): {fix}") from None
    try:
        # 'local': a fresh instance even where `ray start` left one behind (plain ray.init() would join it)
        ray.init(address=backend.address or "local", include_dashboard=False, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as error:
        raise ConfigError(f"no Ray cluster at {backend.address!r} ({error}): {fix}") from None
    free = ray.available_resources().get("CPU", 0)
    if free < 1:
        ray.shutdown()
        raise ConfigError(f"the Ray cluster at {backend.address or 'this machine'} has no free CPU ({free:g}): wait for its other jobs, "
                          "or add a node with `ray start --address <head>:6379`")
