"""What a worker does with a task: run `glimpse` in a scratch directory of its own, check what
it wrote, and hand the files back.

The scratch directory is the worker's (Dask's ``local_directory``), so nothing a task writes
reaches the output directory until the task has succeeded: a worker killed mid-task leaves at
most a scratch directory behind, never a file under its final name. glimpse runs under
``setpriv --pdeathsig KILL`` where that exists (util-linux), so it dies with the worker instead
of rendering on as an orphan.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from .checks import is_temporary
from .plan import Task

STDERR_TAIL_LINES = 20


class GlimpseFailed(Exception):
    """glimpse exited with an error, or left an incomplete output: the task, its command, the
    exit code and the tail of its stderr."""

    def __init__(self, key: str, label: str, argv: list[str], returncode: int, tail: str,
                 worker: str, why: str = ""):
        super().__init__(key, label, argv, returncode, tail, worker, why)
        self.key, self.label, self.argv = key, label, argv
        self.returncode, self.tail, self.worker, self.why = returncode, tail, worker, why

    def __str__(self) -> str:
        what = self.why or f"glimpse exited with status {self.returncode}"
        return f"{self.label}: {what} on {self.worker}\n  command: {' '.join(self.argv)}\n" + \
            "\n".join(f"  | {line}" for line in self.tail.splitlines())


def _worker():
    """(address, local directory, threads of the worker) — or this process when not on one."""
    try:
        from distributed import get_worker

        w = get_worker()
        return w.address, w.local_directory, w.state.nthreads
    except (ImportError, ValueError):
        return f"{socket.gethostname()} (pid {os.getpid()})", None, 1


def task_threads(requested: int | None, worker_threads: int) -> int:
    """glimpse's ``-t``: as asked, else the cores shared among the worker's task slots."""
    if requested:
        return requested
    try:  # the cores this process may run on (a batch job's allocation), not the node's
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return max(1, cores // max(1, worker_threads))


def _tail(text: bytes, lines: int = STDERR_TAIL_LINES) -> str:
    return "\n".join(text.decode(errors="replace").splitlines()[-lines:])


def run_task(task: Task, inputs: dict[str, bytes], glimpse: str, threads: int | None = None,
             scratch_parent: str | None = None) -> dict:
    """Runs one task; returns its files (relative path → bytes) and how it ran. Raises
    GlimpseFailed when glimpse fails or its output does not pass the task's checks."""
    address, local_dir, worker_threads = _worker()
    n = task_threads(threads, worker_threads)
    scratch = Path(tempfile.mkdtemp(prefix="glimpse-task-", dir=scratch_parent or local_dir))
    argv = [glimpse, *task.argv, "-t", str(n)]
    try:
        for rel, data in inputs.items():
            p = scratch / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        for rel in [c.path for c in task.checks.items] + [task.stdout, task.stderr]:
            if rel:
                (scratch / rel).parent.mkdir(parents=True, exist_ok=True)
        cmd = argv
        if shutil.which("setpriv"):
            cmd = ["setpriv", "--pdeathsig", "KILL", "--", *argv]
        t0 = time.monotonic()
        proc = subprocess.run(cmd, cwd=scratch, stdin=subprocess.DEVNULL, capture_output=True)
        seconds = time.monotonic() - t0
        if proc.returncode != 0:
            raise GlimpseFailed(task.key, task.label, argv, proc.returncode, _tail(proc.stderr),
                                address)
        why = task.checks.verify(scratch)
        if why is not None:
            raise GlimpseFailed(task.key, task.label, argv, 0, _tail(proc.stderr), address,
                                why=f"glimpse exited 0 but its output is incomplete: {why}")
        files: dict[str, bytes] = {}
        for p in sorted(scratch.rglob("*")):
            rel = p.relative_to(scratch).as_posix()
            if p.is_file() and rel not in inputs and not is_temporary(p.name):
                files[rel] = p.read_bytes()
        logs: dict[str, bytes] = {}
        for rel, data in ((task.stdout, proc.stdout), (task.stderr, proc.stderr)):
            if rel:
                logs[rel] = logs.get(rel, b"") + data
        files.update(logs)
        return {
            "key": task.key,
            "files": files,
            "seconds": seconds,
            "worker": address,
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "threads": n,
        }
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
