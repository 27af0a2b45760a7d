"""Prints the table of benches/cluster/measure.sh and the scaling estimate's inputs and results
(python benches/cluster/table.py OUT_DIR). The estimate schedules the measured per-task times
(greedy, longest first, a task once its inputs exist) on M machines like the one measured
(one task at a time each, glimpse -t 2) — what Amdahl's law gives for this task graph."""

from __future__ import annotations

import json
import math
import sys
from collections import defaultdict
from pathlib import Path

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/cluster-bench")
LINK = 125e6  # bytes/s: an assumed 1 Gb/s between a worker and the driver


def summary(name: str) -> dict:
    return json.loads((out / f"{name}.json").read_text())


timed = {}
for line in (out / "timed.jsonl").read_text().splitlines():
    r = json.loads(line)
    timed[r["name"]] = r


def share(n: str) -> float:
    """The share of the machine's busy CPU a step had: own / (own + others'). On a machine
    others kept busy, a CPU-bound step would have taken about wall × share alone."""
    r = timed[n]
    return r["own_cpu"] / (r["own_cpu"] + r["foreign_cpu"])


def alone(n: str) -> float:
    return timed[n]["wall"] * share(n)


def fit(xs, ys):
    """Least-squares line y = a + b x."""
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    return my - b * mx, b


def task_sum(s: dict, kind: str | None = None) -> float:
    return sum(r["seconds"] for r in s["results"] if kind is None or r["kind"] == kind)


print("| what | one process (`--serial`, glimpse -t 2) | two local workers (glimpse -t 1 each) | one ÷ two |")
print("|---|---|---|---|")
for name, what, limited in (("ref4", "4-part reference, two-rooms 512², 4 × 64 spp", False),
                            ("race12", "12-run race, glass-egg 256², 4 methods × 3 seeds × 5 s", True)):
    for r in sorted({int(n.rsplit("-r", 1)[1]) for n in timed if n.startswith(f"{name}-serial-r")}):
        a, b = (f"{name}-serial-r{r}", f"{name}-workers2-r{r}")

        def cell(n):
            t, s = timed[n], summary(n)
            c = (f"{t['wall']:.1f} s wall ({task_sum(s):.1f} s in tasks); CPU {t['own_cpu']:.0f} s "
                 f"own, {t['foreign_cpu']:.0f} s others'")
            return c if limited else c + f"; alone ≈ {alone(n):.0f} s"

        ratio = timed[a]["wall"] / timed[b]["wall"]
        extra = "" if limited else f" (alone {alone(a) / alone(b):.2f})"
        print(f"| {what} | {cell(a)} | {cell(b)} | {ratio:.2f}{extra} |")

comb = [(int(n.split("-")[1]), alone(n)) for n in timed if n.startswith("combine-")]
c0, c1 = fit([c[0] for c in comb], [c[1] for c in comb])
# what a 64-spp two-rooms part hands back (EXR, PNGs, log)
part_bytes = max(r["bytes"] for r in summary("ref4-workers2-r1")["results"] if r["kind"] == "part")
print()
print("(times below: alone ≈ wall × own / (own + others') CPU, the machine being shared)")
print("combine (two-rooms 512²): " + ", ".join(f"{n} parts {t:.2f} s" for n, t in comb)
      + f" → {c0:.2f} s + {c1:.3f} s/part; a part is {part_bytes / 1e6:.1f} MB")

spp = defaultdict(dict)
for n, r in timed.items():
    if n.startswith("spp-"):
        _, rest = n.split("-", 1)
        scene, k = rest.rsplit("-", 1)
        spp[scene][int(k)] = alone(n)
rate = {}
for s, d in spp.items():
    a, b = fit(list(d), list(d.values()))
    rate[s] = (a, b)
print("reference cost per sample (glimpse -t 2): " + ", ".join(
    f"{s} {b * 1e3:.0f} ms/spp + {a:.1f} s" for s, (a, b) in rate.items()))

lite = summary("results-lite")
for r in lite["results"]:  # the step's share of a busy machine, task by task
    r["seconds"] *= share("results-lite")
by_kind = defaultdict(list)
for r in lite["results"]:
    by_kind[r["kind"]].append(r)
print("results run, other tasks (one process, -t 2): " + ", ".join(
    f"{k} {len(v)} × {sum(r['seconds'] for r in v) / len(v):.2f} s" for k, v in by_kind.items()))
race = summary("race12-serial-r1")
overhead = sum(r["seconds"] - 5 for r in race["results"]) / len(race["results"])
print(f"a 5-s race run takes {5 + overhead:.2f} s in its task (analysis, writing, measuring)")


# ------------------------------------------------------------------------------------------
# The estimate: tasks (duration, deps) scheduled on M machines.

def schedule(tasks: dict[str, tuple[float, tuple[str, ...]]], machines: int,
             transfer: dict[str, float] | None = None) -> float:
    """Makespan of greedy list scheduling, longest task first among the ready ones."""
    transfer = transfer or {}
    finish: dict[str, float] = {}
    free = [0.0] * machines
    left = dict(tasks)
    while left:
        ready = [(k, v) for k, v in left.items() if all(d in finish for d in v[1])]
        k, (dur, deps) = max(ready, key=lambda kv: kv[1][0])
        start_ok = max([finish[d] for d in deps], default=0.0) + transfer.get(k, 0.0)
        i = min(range(machines), key=lambda j: max(free[j], start_ok))
        start = max(free[i], start_ok)
        finish[k] = free[i] = start + dur
        del left[k]
    return max(finish.values())


def reference_graph(scene: str, total_spp: int, part_spp: int) -> tuple[dict, dict]:
    a, b = rate[scene]
    n = total_spp // part_spp
    tasks = {f"p{i}": (a + b * part_spp, ()) for i in range(n)}
    tasks["combine"] = (c0 + c1 * n, tuple(tasks))
    # the parts go to the driver and from it to the combine's worker
    return tasks, {"combine": 2 * n * part_bytes / LINK}


print()
print("estimate, 64k-spp two-rooms reference (64 parts of 1024 spp):")
for m in (1, 8, 64):
    t, tr = reference_graph("two-rooms", 65536, 1024)
    span = schedule(t, m, tr if m > 1 else None)
    serial_part = t["combine"][0] + (tr["combine"] if m > 1 else 0)
    print(f"  {m:>2} machines: {span / 3600:.2f} h ({span:.0f} s); combine + transfer "
          f"{serial_part:.0f} s = {serial_part / span:.1%} of it")


def results_graph(ref_parts: int = 1) -> dict:
    tasks: dict[str, tuple[float, tuple[str, ...]]] = {}
    lite_by_key = {r["key"]: r for r in lite["results"]}
    scenes = ["glass-egg", "cornell-bunny", "metal-ring", "two-rooms"]
    for s in scenes:
        a, b = rate[s]
        # the 1024-spp reference: its measured 64-spp task plus 960 spp at the measured rate
        t64 = lite_by_key[f"ref/{s}.exr"]["seconds"]
        full = t64 + b * (1024 - 64)
        if ref_parts == 1:
            tasks[f"ref/{s}"] = (full, ())
        else:
            for i in range(ref_parts):
                tasks[f"ref/{s}/p{i}"] = (a + (full - a) / ref_parts, ())
            tasks[f"ref/{s}"] = (c0 + c1 * ref_parts, tuple(f"ref/{s}/p{i}" for i in range(ref_parts)))
        # ref-lpt: 256², 512 spp; the 512² scenes' cost per sample a quarter of their 512² one
        t64 = lite_by_key[f"ref-lpt/{s}.exr"]["seconds"]
        tasks[f"ref-lpt/{s}"] = (t64 + (b if s == "glass-egg" else b / 4) * (512 - 64), ())
        for m in ("pt", "om", "vb+ab", "vc+ab"):
            tasks[f"run/{s}/{m}"] = (40 + overhead, (f"ref/{s}",))
    for r in lite["results"]:
        if r["kind"] in ("pre", "approx", "sweep"):
            dep = ()
            if r["kind"] == "approx":
                dep = (f"ref/{r['key'].split('/')[1]}",)
            if r["kind"] == "sweep":
                dep = (f"ref-lpt/{r['key'].split('/')[1].split('.')[0]}",)
            tasks[r["key"]] = (r["seconds"], dep)
    return tasks


print("estimate, the full results run (references 1024 spp, 16 runs × 40 s, 48 preprocessing "
      "runs, 12 approximations, 4 + 16 sweep tasks):")
g1 = results_graph()
total = sum(d for d, _ in g1.values())
print(f"  task time in all {total / 60:.1f} min; longest task {max(d for d, _ in g1.values()):.0f} s")
for m in (1, 8, 64):
    span = schedule(g1, m)
    g8 = results_graph(ref_parts=8)
    span8 = schedule(g8, m)
    print(f"  {m:>2} machines: {span / 60:.1f} min ({total / span:.1f}×); with the references "
          f"in 8 parts {span8 / 60:.1f} min ({total / span8:.1f}×)")
print("other work on the machine during each step (CPU s), attempts: " + ", ".join(
    f"{n} {r['foreign_cpu']:.1f} ({r['attempts']})" for n, r in timed.items()))
