"""The driver on a LocalCluster of two worker processes, with tiny scenes."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from glimpse_cluster.driver import DaskBackend, execute
from glimpse_cluster.plan import parse

from conftest import CLUSTER_DIR, assert_same_channels, header_of, render_in_process

SEEDS = [1000003, 1000004, 1000005, 1000006]


def plan_of(res: str, spp: int, seeds=SEEDS, runs: bool = False):
    p = {"resolution": {"glass-egg": res},
         "reference": [{"scene": "glass-egg", "spp": spp, "seeds": seeds}]}
    if runs:
        p["runs"] = [{"scenes": ["glass-egg"], "methods": ["pt", "vc+ab"], "seeds": [1, 2],
                      "time": 0.3, "reference": True}]
    return parse(p)


def combined_in_one_process(glimpse: str, d: Path, res: str, spp: int, seeds=SEEDS) -> Path:
    """The same parts rendered here one after another, combined by `glimpse reference
    --combine`: what a user does on one machine."""
    d.mkdir(parents=True, exist_ok=True)
    parts = []
    for s in seeds:
        parts.append(str(d / f"part{s}.exr"))
        render_in_process(glimpse, ["reference", "glass-egg", "--resolution", res, "--spp",
                                    str(spp), "--seed", str(s), "-o", parts[-1]], d)
    render_in_process(glimpse, ["reference", "glass-egg", "--combine", *parts, "-o",
                                str(d / "combined.exr")], d)
    return d / "combined.exr"


@pytest.fixture(scope="module")
def reference_run(glimpse, client, tmp_path_factory):
    out = tmp_path_factory.mktemp("cluster-out")
    plan = plan_of("16x16", 16, runs=True)
    log: list[str] = []
    s = execute(plan, out, DaskBackend(client), glimpse, threads=1, say=log.append)
    assert s.ok, "\n".join(log)
    return plan, out, s


def test_four_parts_on_two_workers_equal_the_in_process_combine(glimpse, reference_run, tmp_path):
    plan, out, s = reference_run
    assert len(s.done) == 9 and s.submitted == 9
    assert len({r["worker"] for r in s.results}) == 2, "both workers took tasks"
    local = combined_in_one_process(glimpse, tmp_path, "16x16", 16)
    assert_same_channels(out / "ref/glass-egg.exr", local)
    for seed in SEEDS:
        assert_same_channels(out / f"ref/parts/glass-egg.s{seed}.exr", tmp_path / f"part{seed}.exr")
    h = header_of(out / "ref/glass-egg.exr")
    assert h["referenceSpp"] == 64 and h["referenceSeed"] == "+".join(map(str, SEEDS))


def test_the_gathered_directory_is_what_glimpse_report_reads(glimpse, reference_run):
    _, out, _ = reference_run
    assert sorted(p.name for p in (out / "runs/glass-egg").iterdir()) == \
        ["pt.s1", "pt.s2", "vc+ab.s1", "vc+ab.s2"]
    r = subprocess.run([glimpse, "report", str(out), "-o", str(out / "report.html")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    html = (out / "report.html").read_text()
    assert "glass-egg" in html and "vc+ab.s2" in html and "pt.s1" in html
    assert not [p for p in out.rglob(".*.tmp-*")], "no temporary file was gathered"


def test_a_rerun_does_no_work_and_a_deleted_output_is_made_again(glimpse, client, reference_run):
    plan, out, _ = reference_run
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    s = execute(plan, out, DaskBackend(client), glimpse, threads=1, say=lambda m: None)
    assert s.ok and s.submitted == 0 and s.done == [] and len(s.complete) == 9
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == before
    # A lost part alone is not needed while its combined reference is complete …
    (out / "ref/parts/glass-egg.s1000005.exr").unlink()
    s = execute(plan, out, DaskBackend(client), glimpse, threads=1, say=lambda m: None)
    assert s.submitted == 0 and s.not_needed == ["ref/parts/glass-egg.s1000005.exr"]
    # … without it, the part and the combine are made again, nothing else.
    (out / "ref/glass-egg.exr").unlink()
    s = execute(plan, out, DaskBackend(client), glimpse, threads=1, say=lambda m: None)
    assert s.ok and s.submitted == 2
    assert s.done == ["ref/parts/glass-egg.s1000005.exr", "ref/glass-egg.exr"]


def test_a_killed_worker_still_gives_the_complete_reference(glimpse, client, tmp_path):
    res, spp = "32x32", 512  # ≈ 1.5 s a part on one thread: time to kill a worker mid-part
    plan = plan_of(res, spp)
    out = tmp_path / "out"
    pids = client.run(os.getpid)  # worker address → its process id
    done: dict = {}
    log: list[str] = []
    th = threading.Thread(target=lambda: done.update(
        s=execute(plan, out, DaskBackend(client), glimpse, threads=1, say=log.append)))
    th.start()
    victim = None
    deadline = time.monotonic() + 60
    while victim is None and time.monotonic() < deadline:
        for addr, pid in pids.items():
            for child in psutil.Process(pid).children():
                try:
                    cmd = child.cmdline()
                except psutil.NoSuchProcess:
                    continue
                if cmd and cmd[0] == glimpse and "--seed" in cmd:
                    victim = addr, pid, child, int(cmd[cmd.index("--seed") + 1])
        time.sleep(0.02)
    assert victim is not None, "no worker ever ran glimpse"
    addr, pid, child, seed = victim
    os.kill(pid, signal.SIGKILL)  # the worker process, mid-task
    th.join(timeout=180)
    s = done["s"]
    assert s.ok, "\n".join(log)
    assert len(s.done) == 5
    # glimpse died with its worker (no orphan rendering on), and its part was rendered again
    # by a live worker process.
    gone, alive = psutil.wait_procs([child], timeout=10)
    assert not alive, f"glimpse {child.pid} outlived its killed worker"
    (redo,) = [r for r in s.results if r["key"] == f"ref/parts/glass-egg.s{seed}.exr"]
    assert redo["pid"] != pid
    local = combined_in_one_process(glimpse, tmp_path / "local", res, spp)
    assert_same_channels(out / "ref/glass-egg.exr", local)
    assert not [p for p in out.rglob(".*.tmp-*")]
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it


def failing_glimpse(tmp_path: Path, glimpse: str, seed: int) -> tuple[Path, Path]:
    """glimpse, except that it fails for --seed `seed`; every call is logged to a file."""
    calls = tmp_path / "calls.log"
    wrapper = tmp_path / "glimpse-failing"
    wrapper.write_text(f"""#!/bin/sh
echo "$*" >> {shlex.quote(str(calls))}
case " $* " in *" --seed {seed} "*) echo "injected failure for seed {seed}" >&2; exit 3;; esac
exec {shlex.quote(glimpse)} "$@"
""")
    wrapper.chmod(0o755)
    return wrapper, calls


def test_a_part_failing_twice_is_reported_and_nothing_is_combined(glimpse, client, tmp_path):
    wrapper, calls = failing_glimpse(tmp_path, glimpse, 1000005)
    plan = plan_of("16x16", 8, runs=True)
    out = tmp_path / "out"
    s = execute(plan, out, DaskBackend(client, retries=1), str(wrapper), threads=1,
                say=lambda m: None)
    assert not s.ok
    key = "ref/parts/glass-egg.s1000005.exr"
    assert list(s.failed) == [key]
    msg = s.failed[key]
    assert "failed 2 times" in msg and "scene glass-egg, seed 1000005" in msg
    assert "injected failure for seed 1000005" in msg and "status 3" in msg
    tried = [line for line in calls.read_text().splitlines() if "--seed 1000005" in line]
    assert len(tried) == 2
    assert not calls.read_text().count("--combine")  # never combined without it
    assert not (out / "ref/glass-egg.exr").exists()
    assert set(s.blocked) == {"ref/glass-egg.exr"} | {
        f"runs/glass-egg/{m}.s{i}/{m}.exr" for m in ("pt", "vc+ab") for i in (1, 2)}
    assert len(s.done) == 3  # the other parts are kept


def test_the_cli_exits_non_zero_and_names_the_failed_part(glimpse, tmp_path):
    wrapper, _ = failing_glimpse(tmp_path, glimpse, 1000004)
    plan = tmp_path / "plan.toml"
    plan.write_text('[[reference]]\nscene = "glass-egg"\nresolution = "16x16"\nspp = 4\n'
                    'parts = 3\n')
    r = subprocess.run([sys.executable, "-m", "glimpse_cluster", "run", str(plan), "--out",
                        str(tmp_path / "out"), "--serial", "--glimpse", str(wrapper)],
                       capture_output=True, text=True, cwd=CLUSTER_DIR)
    assert r.returncode == 1
    assert "FAILED reference part glass-egg seed 1000004 failed 2 times" in r.stderr
    assert "| injected failure for seed 1000004" in r.stderr
    assert "blocked combine glass-egg" in r.stderr
    assert not (tmp_path / "out/ref/glass-egg.exr").exists()
