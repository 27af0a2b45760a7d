"""The plan: its tasks, and the plans it refuses (no cluster, no glimpse)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from glimpse_cluster.plan import PlanError, load, parse, select

from conftest import CLUSTER_DIR

REF4 = {
    "resolution": {"glass-egg": "16x16"},
    "reference": [{"scene": "glass-egg", "spp": 16, "seeds": [11, 12, 13, 14]}],
}


def test_a_reference_of_four_seeds_is_four_parts_and_a_combine():
    plan = parse(REF4 | {"runs": [{"scenes": ["glass-egg"], "methods": ["pt", "vc+ab"],
                                    "seeds": [1, 2], "time": 1, "reference": True}]})
    kinds = [t.kind for t in plan.tasks]
    assert kinds == ["part"] * 4 + ["combine"] + ["run"] * 4
    parts = plan.tasks[:4]
    assert [t.seed for t in parts] == [11, 12, 13, 14]
    assert parts[0].argv == ("reference", "glass-egg", "--resolution", "16x16", "--spp", "16",
                             "--seed", "11", "-o", "ref/parts/glass-egg.s11.exr")
    combine = plan.tasks[4]
    assert combine.argv[:3] == ("reference", "glass-egg", "--combine")
    assert combine.deps == tuple(t.key for t in parts) and combine.key == "ref/glass-egg.exr"
    # its completeness: the summed samples and the seeds in order
    assert dict(combine.checks.items[0].attrs) == {"referenceSpp": "64",
                                                   "referenceSeed": "11+12+13+14"}
    run = plan.tasks[5]
    assert run.key == "runs/glass-egg/pt.s1/pt.exr" and run.deps == ("ref/glass-egg.exr",)
    assert "--reference" in run.argv and run.stderr == "runs/glass-egg/pt.s1/summary.txt"
    # one seed: the report's runs/<scene>/<method>/<method>.csv
    one = parse(REF4 | {"runs": [{"scenes": ["glass-egg"], "methods": ["vb+ab"], "time": 1}]})
    assert one.tasks[-1].key == "runs/glass-egg/vb+ab/vb+ab.exr"


def test_a_seed_twice_in_one_reference_is_refused():
    with pytest.raises(PlanError, match="seed 12 more than once"):
        parse({"reference": [{"scene": "glass-egg", "seeds": [11, 12, 12]}]})


def test_runs_sharing_a_seed_of_their_reference_are_refused():
    with pytest.raises(PlanError, match="seed 13 is one of reference 'glass-egg'"):
        parse(REF4 | {"runs": [{"scenes": ["glass-egg"], "methods": ["pt"], "seeds": [13],
                                "time": 1, "reference": True}]})


def test_other_bad_plans_say_where():
    with pytest.raises(PlanError, match="unknown key"):
        parse({"reference": [{"scene": "glass-egg", "sp": 3}]})
    with pytest.raises(PlanError, match="two references of that name"):
        parse({"reference": [{"scene": "glass-egg"}, {"scene": "glass-egg"}]})
    run = {"scenes": ["glass-egg"], "methods": ["pt"], "time": 1}
    with pytest.raises(PlanError, match="both write runs/glass-egg/pt/pt.exr"):
        parse({"runs": [run, run | {"time": 2}]})
    with pytest.raises(PlanError, match="no reference 'metal-ring'"):
        parse(REF4 | {"runs": [{"scenes": ["metal-ring"], "methods": ["pt"], "time": 1,
                                "reference": True}]})
    with pytest.raises(PlanError, match="resolution"):
        parse({"reference": [{"scene": "glass-egg", "resolution": "16by16"}]})


def test_the_sample_plans_parse():
    for p in sorted((CLUSTER_DIR / "plans").glob("*.toml")):
        assert load(p).tasks, p


def test_nothing_is_complete_in_an_empty_directory(tmp_path):
    plan = parse(REF4)
    sel = select(plan, tmp_path)
    assert len(sel.todo) == 5 and not sel.complete
    assert sel.why["ref/glass-egg.exr"] == "ref/glass-egg.exr: missing"


def test_the_cli_refuses_a_repeated_seed_before_any_work(tmp_path):
    plan = tmp_path / "p.toml"
    plan.write_text('[[reference]]\nscene = "glass-egg"\nseeds = [5, 6, 5]\n')
    r = subprocess.run([sys.executable, "-m", "glimpse_cluster", "run", str(plan), "--out",
                        str(tmp_path / "out"), "--serial", "--glimpse", "/nonexistent"],
                       capture_output=True, text=True, cwd=CLUSTER_DIR)
    assert r.returncode == 2, r.stderr
    assert "seed 5 more than once" in r.stderr
    assert not (tmp_path / "out").exists()


def test_the_slurm_job_script_runs_one_worker_per_job_with_one_task_slot():
    r = subprocess.run([sys.executable, "-m", "glimpse_cluster", "jobscript", "--jobqueue",
                        "slurm", "--job-cores", "32", "--job-memory", "64GB", "--walltime",
                        "02:00:00", "--queue", "render", "--job-directive=--exclusive"],
                       capture_output=True, text=True, cwd=CLUSTER_DIR, timeout=120)
    assert r.returncode == 0, r.stderr
    s = r.stdout
    for line in ("#SBATCH --cpus-per-task=32", "#SBATCH -t 02:00:00", "#SBATCH -p render",
                 "#SBATCH --exclusive", "dask_worker tcp://SCHEDULER:8786 --name glimpse-worker "
                 "--nthreads 1 "):
        assert line in s, s
    assert s.count("--nthreads") == 1


def test_the_results_plan_is_run_sh():
    """cluster/plans/results.toml makes the commands and the layout of benches/results/run.sh."""
    plan = load(CLUSTER_DIR / "plans/results.toml")
    by = {t.key: t for t in plan.tasks}
    count = {}
    for t in plan.tasks:
        count[t.kind] = count.get(t.kind, 0) + 1
    assert count == {"reference": 8, "run": 16, "pre": 48, "approx": 12, "sweep": 16}
    assert by["ref/glass-egg.exr"].argv == (
        "reference", "glass-egg", "--resolution", "256x256", "--spp", "1024", "--seed",
        "1000003", "-o", "ref/glass-egg.exr")
    assert by["runs/two-rooms/pt/pt.exr"].argv == (
        "render", "two-rooms", "--method", "pt", "--spp", "1048576", "--time", "40", "--seed",
        "0", "--reference", "ref/two-rooms.exr", "-o", "runs/two-rooms/pt/pt.exr")
    assert by["runs/two-rooms/pt/pt.exr"].stderr == "runs/two-rooms/pt/summary.txt"
    assert by["pre/run3/metal-ring.vb.json"].argv == (
        "render", "metal-ring", "--method", "vb", "--time", "0.001", "--no-intermediates",
        "-o", "pre/run3/metal-ring.vb.exr", "--stats-json", "pre/run3/metal-ring.vb.json")
    assert by["approx/glass-egg/lean.exr"].argv[-5:] == (
        "-v", "--reference", "ref/glass-egg.exr", "-o", "approx/glass-egg/lean.exr")
    sweep = by["sweep/cornell-bunny.k160.csv"]
    assert sweep.argv == (
        "bench", "estimate", "cornell-bunny", "--resolution", "256x256", "--k", "160",
        "--reference", "ref-lpt/cornell-bunny.exr", "--overlaps", "0.95,0.85,0.75,0.6,0.5",
        "--csv", "sweep/cornell-bunny.k160.csv")
    assert sweep.deps == ("ref-lpt/cornell-bunny.exr",) and sweep.stdout == "sweep/cornell-bunny.k160.md"
