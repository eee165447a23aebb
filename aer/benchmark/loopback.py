"""A real Ray cluster on this machine's loopback interface, for the cluster benchmark and the Ray tests.

Each node is a ``ray start --node-ip-address 127.0.0.1`` (one CPU, no dashboard, no usage stats) in a
session of its own, so that one node can be stopped alone (every process of its session killed) and no
other Ray instance on the machine is touched (``ray stop`` would stop them all). ``ray.cluster_utils.Cluster``
cannot be used here: it names its nodes by the machine's outward address, not 127.0.0.1.

Ray (2.61) starts nodes with token authentication: ``ray start`` refuses to run without a token, while a
local ``ray.init()`` makes one. Before its first node the cluster makes sure one exists (Ray's own
``ray get-auth-token --generate``, which writes ``~/.ray/auth_token`` only when there is none), under a file
lock, so that parallel test workers end up with one token, which the nodes and the driver all read.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path


class LoopbackCluster:
    """A Ray head node and ``workers`` worker nodes on 127.0.0.1, one CPU each; a context manager that stops
    them all on exit. ``address``: what ``--backend.address`` takes."""

    def __init__(self, workers: int = 1):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        self.address = f"127.0.0.1:{port}"
        ensure_auth_token()
        self.head = self._start(["--head", "--port", str(port), "--include-dashboard=false"])
        self.workers: list[int] = []
        for _ in range(workers):
            self.add_worker()

    def add_worker(self) -> int:
        """Start one more worker node; returns its session id (for :meth:`stop`)."""
        self.workers.append(self._start(["--address", self.address]))
        return self.workers[-1]

    def stop(self, session: int) -> None:
        """Kill every process of the node started in ``session``."""
        rows = subprocess.run(["ps", "-eo", "pid=,sid="], capture_output=True, text=True).stdout.split("\n")
        for pid, sid in (row.split() for row in rows if row.strip()):
            if int(sid) == session:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)

    def close(self) -> None:
        """Stop every node, the workers first."""
        for session in [*self.workers, self.head]:
            self.stop(session)

    def __enter__(self) -> LoopbackCluster:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @staticmethod
    def _start(args: list[str]) -> int:
        """``ray start`` one node in a new session; returns the session's id (the node's daemons stay in it)."""
        common = ["--node-ip-address", "127.0.0.1", "--num-cpus", "1", "--disable-usage-stats"]
        start = subprocess.Popen([str(Path(sys.executable).with_name("ray")), "start", *args, *common], start_new_session=True,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        _, err = start.communicate(timeout=120)
        if start.returncode != 0:
            raise RuntimeError(f"`ray start {' '.join(args)}` failed: {err[-2000:]}")
        return start.pid


def ensure_auth_token() -> None:
    """Make sure Ray has an authentication token (``~/.ray/auth_token``, or whatever ``RAY_AUTH_TOKEN`` /
    ``RAY_AUTH_TOKEN_PATH`` name): ``ray get-auth-token --generate``, one process at a time."""
    lock_path = Path.home() / ".ray" / "auth_token.lock"
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = subprocess.run([str(Path(sys.executable).with_name("ray")), "get-auth-token", "--generate"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=60)
    if done.returncode != 0:
        raise RuntimeError(f"`ray get-auth-token --generate` failed: {done.stderr[-2000:]}")
