"""Completeness from the files themselves, and glimpse's atomic writes: a glimpse killed while
it writes leaves no file under the final name, and a plan re-run renders it again."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from glimpse_cluster.checks import Check, parts_are_independent
from glimpse_cluster.driver import SerialBackend, execute
from glimpse_cluster.plan import parse, select

from conftest import render_in_process


def part(glimpse: str, d: Path, seed: int, res: str = "16x16") -> Path:
    out = d / f"p{seed}.exr"
    render_in_process(glimpse, ["reference", "glass-egg", "--resolution", res, "--spp", "4",
                                "--seed", str(seed), "-o", str(out)], d)
    return out


def test_an_exr_is_complete_when_its_header_is_the_plans(glimpse, tmp_path):
    p = part(glimpse, tmp_path, 7)
    ok = Check("exr", p.name, attrs=(("referenceSpp", "4"), ("referenceSeed", "7")), size=(16, 16))
    assert ok.verify(tmp_path) is None
    assert Check("exr", p.name, attrs=(("referenceSeed", "8"),)).verify(tmp_path) == \
        "p7.exr: referenceSeed is 7, the plan asks for 8"
    assert "32x32" in Check("exr", p.name, size=(32, 32)).verify(tmp_path)
    # A truncated file under the final name (never glimpse's doing) is not complete either.
    cut = tmp_path / "cut.exr"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    assert "unreadable" in Check("exr", "cut.exr").verify(tmp_path)


def test_a_combine_refuses_parts_that_repeat_a_seed(glimpse, tmp_path):
    a, b = part(glimpse, tmp_path, 1), part(glimpse, tmp_path, 2)
    assert parts_are_independent([a, b], [1, 2]) is None
    shutil.copy(a, b)  # b now holds seed 1's samples under seed 2's name
    why = parts_are_independent([a, b], [1, 2])
    assert "the same referenceSeed 1" in why
    assert "not the plan's" in parts_are_independent([a], [3])


def test_a_glimpse_killed_mid_write_leaves_no_final_file_and_is_rendered_again(glimpse, tmp_path):
    # The plan's own task, run by hand the way a worker would, and killed while the EXR is
    # being written (the temporary name exists, the final one not yet).
    plan = parse({"resolution": {"glass-egg": "256x256"},
                  "reference": [{"scene": "glass-egg", "spp": 1, "seeds": [5]}]})
    (task,) = plan.tasks
    final = tmp_path / task.key
    for _attempt in range(5):
        shutil.rmtree(tmp_path / "ref", ignore_errors=True)
        final.parent.mkdir(parents=True)
        p = subprocess.Popen([glimpse, *task.argv, "-t", "1"], cwd=tmp_path,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        tmp = final.with_name(f".{final.name}.tmp-{p.pid}")
        while p.poll() is None and not tmp.exists():
            pass
        caught = p.poll() is None
        if caught:
            os.kill(p.pid, signal.SIGKILL)
        p.wait()
        if caught and tmp.exists():
            break
    else:
        pytest.fail("never caught glimpse while it wrote the EXR")
    assert not final.exists(), "a killed glimpse left a file under the final name"
    size = tmp.stat().st_size
    # The driver takes no temporary name: the task is still to do, and a run renders it.
    assert select(plan, tmp_path).why[task.key] == f"{task.key}: missing"
    s = execute(plan, tmp_path, SerialBackend(), glimpse, threads=1, say=lambda m: None)
    assert s.ok and s.done == [task.key] and s.submitted == 1
    assert task.checks.verify(tmp_path) is None
    assert tmp.stat().st_size == size  # left alone: never read, never renamed
