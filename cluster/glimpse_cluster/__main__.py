"""python -m glimpse_cluster: run a plan of glimpse references, runs and sweeps on Dask."""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

from .driver import DaskBackend, SerialBackend, execute
from .plan import PlanError, load, select

REPO = Path(__file__).resolve().parents[2]

EPILOG = """\
examples:
  python -m glimpse_cluster run cluster/plans/two-rooms-4096.toml --out out/cluster --local-workers 2
  python -m glimpse_cluster run PLAN.toml --out /shared/out --scheduler tcp://10.0.0.1:8786 \\
      --glimpse /shared/bin/glimpse
  python -m glimpse_cluster run PLAN.toml --out /shared/out --jobqueue slurm --jobs 8 \\
      --job-cores 32 --job-memory 64GB --walltime 02:00:00 --glimpse /shared/bin/glimpse
  python -m glimpse_cluster status PLAN.toml --out out/cluster

Re-running a plan runs only what is not complete in --out (decided from the files: EXR header
attributes, a render log's `final` row). Exit status: 0 all done, 1 a task failed (twice) or was
blocked by one that did, 2 a bad plan. See docs/cluster.md.
"""


def default_glimpse() -> str:
    if os.environ.get("GLIMPSE"):
        return os.environ["GLIMPSE"]
    for p in (REPO / "target/release/glimpse", REPO / "target/debug/glimpse"):
        if p.is_file():
            return str(p)
    return "glimpse"


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m glimpse_cluster",
        description="Fan glimpse references (in parts of distinct seeds), render runs and sweeps "
        "out over a Dask cluster; gather the outputs into one directory laid out as "
        "`glimpse report` reads it, and combine reference parts with `glimpse reference "
        "--combine`.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a plan", epilog=EPILOG,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("plan", type=Path, help="the plan (TOML; see cluster/plans/)")
    run.add_argument("--out", type=Path, required=True, help="output directory (the report's layout)")
    run.add_argument("--glimpse", default=default_glimpse(),
                     help="the glimpse binary, as a path valid on every worker "
                     "[default: $GLIMPSE, else target/release/glimpse, else glimpse on PATH]")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a running Dask scheduler, e.g. tcp://host:8786")
    where.add_argument("--scheduler-file", type=Path, metavar="FILE",
                       help="a running scheduler's --scheduler-file (JSON with its address)")
    where.add_argument("--local-workers", type=int, metavar="N",
                       help="start a LocalCluster of N worker processes (the default, with N = 2)")
    where.add_argument("--jobqueue", choices=["slurm", "pbs"],
                       help="start workers as batch jobs with dask-jobqueue (see --jobs …)")
    where.add_argument("--serial", action="store_true",
                       help="no Dask: run the tasks one after another in this process")
    run.add_argument("--threads-per-worker", type=int, default=1, metavar="T",
                     help="task slots per local worker [default: 1]")
    run.add_argument("--task-threads", type=int, metavar="N",
                     help="glimpse -t for every task [default: the worker's cores / its task slots]")
    run.add_argument("--retries", type=int, default=1,
                     help="retries of a failing task: it is reported after 1 + RETRIES failures [default: 1]")
    run.add_argument("--no-report", action="store_true", help="skip the plan's [report] step")
    run.add_argument("--summary-json", type=Path, metavar="FILE",
                     help="write what happened (per-task seconds, workers, failures) as JSON")
    jq = run.add_argument_group("--jobqueue (dask-jobqueue SLURMCluster / PBSCluster)")
    add_jobqueue_args(jq)

    st = sub.add_parser("status", help="what of a plan is complete in --out, and why the rest is not")
    st.add_argument("plan", type=Path)
    st.add_argument("--out", type=Path, required=True)

    js = sub.add_parser("jobscript", help="print the batch script --jobqueue would submit")
    js.add_argument("--jobqueue", choices=["slurm", "pbs"], required=True)
    js.add_argument("--scheduler", default="tcp://SCHEDULER:8786",
                    help="the scheduler address the workers connect to [default: a placeholder]")
    add_jobqueue_args(js)
    return ap


def add_jobqueue_args(g) -> None:
    g.add_argument("--jobs", type=int, default=1, help="batch jobs, one worker each [default: 1]")
    g.add_argument("--job-cores", type=int, default=8,
                   help="cores per job, shared by its task slots (glimpse -t) [default: 8]")
    g.add_argument("--slots-per-job", type=int, default=1,
                   help="tasks a job runs at once [default: 1: one glimpse using every core]")
    g.add_argument("--job-memory", default="16GB", help="memory per job [default: 16GB]")
    g.add_argument("--walltime", default="01:00:00", help="walltime per job [default: 01:00:00]")
    g.add_argument("--queue", help="partition (Slurm) or queue (PBS)")
    g.add_argument("--account", help="account to charge")
    g.add_argument("--job-directive", action="append", default=[], metavar="DIRECTIVE",
                   help="an extra #SBATCH/#PBS directive, e.g. --job-directive=--exclusive (repeatable)")
    g.add_argument("--job-prologue", action="append", default=[], metavar="LINE",
                   help="a shell line run before the worker, e.g. 'source venv/bin/activate' (repeatable)")


def job_kwargs(a) -> dict:
    """One worker process per job with --slots-per-job task slots, the job holding --job-cores
    cores that glimpse's -t shares among the slots."""
    kw = dict(cores=a.slots_per_job, processes=1, memory=a.job_memory, walltime=a.walltime,
              queue=a.queue, account=a.account, job_extra_directives=a.job_directive,
              job_script_prologue=a.job_prologue, python=sys.executable)
    if a.jobqueue == "slurm":
        kw["job_cpu"] = a.job_cores  # --cpus-per-task; the worker's threads are the slots
    else:
        kw["resource_spec"] = f"select=1:ncpus={a.job_cores}:mem={a.job_memory}"
    return kw


def jobqueue_cls(a):
    import dask_jobqueue

    return dask_jobqueue.SLURMCluster if a.jobqueue == "slurm" else dask_jobqueue.PBSCluster


def jobqueue_cluster(a):
    """A SLURMCluster or PBSCluster (its scheduler runs here, the driver's machine)."""
    return jobqueue_cls(a)(**job_kwargs(a))


def run_report(plan, out: Path, glimpse: str) -> int:
    r = plan.report or {}
    cmd = [glimpse, "report", str(out), "-o", str(out / "report.html")]
    if r.get("title"):
        cmd += ["--title", r["title"]]
    if r.get("flip"):
        cmd += ["--flip", ",".join(f"{f:g}" for f in r["flip"])]
    if r.get("markdown"):
        cmd += ["--markdown", str(out / r["markdown"])]
    print("report: " + " ".join(cmd), file=sys.stderr, flush=True)
    return subprocess.run(cmd).returncode


def main(argv: list[str] | None = None) -> int:
    a = parser().parse_args(argv)
    if a.command == "jobscript":
        # The job alone, for a scheduler at --scheduler (no scheduler is started).
        job = jobqueue_cls(a).job_cls(scheduler=a.scheduler, name="glimpse-worker",
                                      **job_kwargs(a))
        print(job.job_script())
        return 0
    try:
        plan = load(a.plan)
    except (PlanError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.command == "status":
        sel = select(plan, a.out)
        for t in sel.complete:
            print(f"complete    {t.key}")
        for t in sel.not_needed:
            print(f"not needed  {t.key} (its combined reference is complete)")
        for t in sel.todo:
            print(f"to run      {sel.why[t.key]}")
        print(f"{len(sel.complete)} complete, {len(sel.todo)} to run, {len(sel.not_needed)} not needed")
        return 0

    cluster = client = None
    if a.serial:
        backend = SerialBackend(retries=a.retries)
    else:
        from distributed import Client, LocalCluster

        if a.scheduler:
            client = Client(a.scheduler)
        elif a.scheduler_file:
            client = Client(scheduler_file=str(a.scheduler_file))
        elif a.jobqueue:
            cluster = jobqueue_cluster(a)
            cluster.scale(jobs=a.jobs)
            client = Client(cluster)
        else:
            cluster = LocalCluster(n_workers=a.local_workers or 2,
                                   threads_per_worker=a.threads_per_worker, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster)
        print(f"dask: {client.scheduler.address}, "
              f"{len(client.scheduler_info(n_workers=-1)['workers'])} workers now",
              file=sys.stderr, flush=True)
        backend = DaskBackend(client, retries=a.retries)
    threads = a.task_threads
    if threads is None and cluster is not None and not a.jobqueue:
        # Local workers share this machine's cores.
        threads = max(1, (os.cpu_count() or 1) // ((a.local_workers or 2) * a.threads_per_worker))
    try:
        summary = execute(plan, a.out, backend, a.glimpse, threads=threads)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    if a.summary_json:
        a.summary_json.parent.mkdir(parents=True, exist_ok=True)
        a.summary_json.write_text(json.dumps({
            "plan": str(a.plan), "wall": summary.wall, "submitted": summary.submitted,
            "done": summary.done, "complete": summary.complete, "failed": summary.failed,
            "blocked": summary.blocked, "results": summary.results}, indent=2))
    if not summary.ok:
        print(f"error: {len(summary.failed)} failed, {len(summary.blocked)} blocked "
              "(above); the outputs that need them were not made", file=sys.stderr)
        return 1
    if plan.report is not None and not a.no_report:
        return 0 if run_report(plan, a.out, a.glimpse) == 0 else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
