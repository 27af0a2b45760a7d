"""The driver: submits a plan's tasks as they become ready, gathers what they write into the
output directory, and says what failed.

A task is submitted once the files it reads are in the output directory (a combine once all its
parts are, a run measured against a reference once that is). Its result — the files glimpse
wrote on the worker — is written into the output directory atomically (temporary name, then
rename), the files its checks name last, and checked again there. A task that fails (glimpse
exits non-zero, or its output is incomplete) is retried once (Dask ``retries``); a worker dying
under it makes the scheduler run it elsewhere (up to ``distributed.scheduler.allowed-failures``
deaths). A task that fails twice is reported with its command and the tail of its stderr, and
every task that needs its output is reported as blocked. A task cancelled because the workers
holding its (scattered) inputs all died is submitted again with its inputs sent anew — a combine never runs without all of
its parts, and refuses parts whose ``referenceSeed`` attributes repeat or differ from the plan.
"""

from __future__ import annotations

import os
import sys
import time
import uuid
from concurrent.futures import CancelledError
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .checks import parts_are_independent
from .plan import Plan, Task, select
from .work import GlimpseFailed, run_task


@dataclass
class Summary:
    submitted: int = 0  # task submissions (a retry inside Dask is not a new submission)
    done: list[str] = field(default_factory=list)
    complete: list[str] = field(default_factory=list)  # complete on disk before the run
    not_needed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # key → what happened
    blocked: dict[str, str] = field(default_factory=dict)  # key → which input failed
    results: list[dict] = field(default_factory=list)  # per task: key, kind, seconds, worker…
    wall: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failed and not self.blocked


def write_atomically(path: Path, data: bytes) -> None:
    """Writes to ``.NAME.tmp-PID`` beside `path`, then renames: a reader sees the whole file or
    none (glimpse's own convention, so re-runs skip such names alike)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def deliver(result: dict, task: Task, root: Path) -> str | None:
    """Writes a task's files under `root`, those its checks read last; None when they then pass
    the checks, else why not."""
    last = [c.path for c in task.checks.items]
    files = result["files"]
    for rel in sorted(files, key=lambda r: (r in last, last.index(r) if r in last else 0, r)):
        write_atomically(root / rel, files[rel])
    return task.checks.verify(root)


def describe_failure(task: Task, exc: BaseException, retries: int) -> str:
    if isinstance(exc, GlimpseFailed):
        seed = f", seed {task.seed}" if task.seed is not None else ""
        return (f"{task.label} failed {retries + 1} times (scene {task.scene}{seed}); last: "
                f"{exc}")
    name = type(exc).__name__
    if name == "KilledWorker":
        return (f"{task.label}: the workers running it died every time ({exc}); "
                "it may crash or exhaust its worker's memory")
    return f"{task.label}: {name}: {exc}"


class DaskBackend:
    """Tasks as Dask futures on `client` (a LocalCluster's or a real scheduler's)."""

    one_at_a_time = False  # every ready task is submitted at once; the scheduler queues them

    def __init__(self, client, retries: int = 1):
        self.client, self.retries = client, retries

    def put(self, data: bytes):
        # On every worker: a worker that dies then loses no input another task needs.
        return self.client.scatter(data, hash=False, broadcast=True)

    def submit(self, task: Task, inputs: dict, glimpse: str, threads: int | None):
        priority = 10 if task.kind in ("part", "reference", "combine") else 0
        slug = task.key.replace("/", "_")
        return self.client.submit(run_task, task, inputs, glimpse, threads,
                                  key=f"glimpse-{slug}-{uuid.uuid4().hex[:8]}",
                                  retries=self.retries, pure=False, priority=priority)

    def wait(self, futures: list) -> list:
        from distributed import wait

        return list(wait(futures, return_when="FIRST_COMPLETED").done)

    @staticmethod
    def outcome(future):
        try:
            return future.result(), None
        except Exception as e:  # noqa: BLE001 — every failure is reported
            return None, e

    @staticmethod
    def release(future):
        future.release()


class _Done:
    def __init__(self, result, exc):
        self.result, self.exc = result, exc


class SerialBackend:
    """Tasks run one after another in this process (no Dask): the one-process baseline."""

    one_at_a_time = True  # a task runs when submitted: submit the next once it is delivered

    def __init__(self, retries: int = 1):
        self.retries = retries

    def put(self, data: bytes):
        return data

    def submit(self, task, inputs, glimpse, threads):
        exc = None
        for _ in range(self.retries + 1):
            try:
                return _Done(run_task(task, inputs, glimpse, threads), None)
            except Exception as e:  # noqa: BLE001
                exc = e
        return _Done(None, exc)

    def wait(self, futures):
        return list(futures)

    @staticmethod
    def outcome(done):
        return done.result, done.exc

    @staticmethod
    def release(done):
        pass


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def execute(plan: Plan, root: Path, backend, glimpse: str, threads: int | None = None,
            say: Callable[[str], None] = _say) -> Summary:
    """Runs what of `plan` is not complete in `root`; returns what happened."""
    t0 = time.monotonic()
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    glimpse = str(Path(glimpse).resolve()) if os.sep in glimpse else glimpse
    sel = select(plan, root)
    s = Summary(complete=[t.key for t in sel.complete], not_needed=[t.key for t in sel.not_needed])
    total = len(sel.todo)
    say(f"plan {plan.source or '(inline)'}: {len(plan.tasks)} tasks — {total} to run, "
        f"{len(sel.complete)} complete in {root}, {len(sel.not_needed)} not needed")
    for t in sel.not_needed:
        say(f"  not needed: {t.label} ({t.key}): its combined reference is complete")
    on_disk = {t.key for t in sel.complete} | {t.key for t in sel.not_needed}
    waiting = list(sel.todo)
    running: dict = {}
    handles: dict[str, object] = {}
    retries = getattr(backend, "retries", 1)
    by_key = plan.by_key()
    resent: dict[str, int] = {}

    def finished() -> int:
        return len(s.done) + len(s.failed) + len(s.blocked)

    while waiting or running:
        still = []
        for t in waiting:
            bad = [d for d in t.deps if d in s.failed or d in s.blocked]
            if bad:
                s.blocked[t.key] = (f"{t.label}: not run, it needs {', '.join(bad)} "
                                    f"({by_key[bad[0]].label}), which failed")
                say(f"[{finished():>3}/{total}] blocked {t.label}: needs {bad[0]}, which failed")
                continue
            if not all(d in on_disk for d in t.deps) or (backend.one_at_a_time and running):
                still.append(t)
                continue
            if t.kind == "combine":
                why = parts_are_independent([root / p for p in t.inputs], list(t.seeds))
                if why is not None:
                    s.failed[t.key] = f"{t.label}: refused: {why}"
                    say(f"[{finished():>3}/{total}] refused {t.label}: {why}")
                    continue
            inputs = {}
            for rel in t.inputs:
                if rel not in handles:
                    handles[rel] = backend.put((root / rel).read_bytes())
                inputs[rel] = handles[rel]
            running[backend.submit(t, inputs, glimpse, threads)] = t
            s.submitted += 1
        waiting = still
        if not running:
            if waiting:  # deps neither on disk nor coming: a plan error
                for t in waiting:
                    s.blocked[t.key] = f"{t.label}: its inputs {', '.join(t.deps)} never appeared"
                waiting = []
            break
        for fut in backend.wait(list(running)):
            t = running.pop(fut)
            result, exc = backend.outcome(fut)
            backend.release(fut)
            if isinstance(exc, CancelledError) and resent.get(t.key, 0) < 3:
                # Its inputs were lost with the workers that held them: send them again.
                resent[t.key] = resent.get(t.key, 0) + 1
                for rel in t.inputs:
                    handles.pop(rel, None)
                say(f"[{finished():>3}/{total}] again {t.label}: {exc}")
                waiting.append(t)
                continue
            if exc is not None:
                s.failed[t.key] = describe_failure(t, exc, retries)
                say(f"[{finished():>3}/{total}] FAILED {s.failed[t.key]}")
                continue
            why = deliver(result, t, root)
            if why is not None:
                s.failed[t.key] = f"{t.label}: delivered but incomplete: {why}"
                say(f"[{finished():>3}/{total}] FAILED {s.failed[t.key]}")
                continue
            on_disk.add(t.key)
            s.done.append(t.key)
            s.results.append({k: v for k, v in result.items() if k != "files"}
                             | {"kind": t.kind, "label": t.label,
                                "bytes": sum(len(b) for b in result["files"].values())})
            say(f"[{finished():>3}/{total}] done {t.label}: {result['seconds']:.2f} s on "
                f"{result['worker']} ({result['threads']} threads)")
    s.wall = time.monotonic() - t0
    say(f"{len(s.done)} done, {len(s.complete)} already complete, {len(s.failed)} failed, "
        f"{len(s.blocked)} blocked; {s.submitted} submitted; {s.wall:.1f} s")
    for msg in list(s.failed.values()) + list(s.blocked.values()):
        say(f"  {msg}")
    return s
