"""Runs one measured step on a machine others may be using, and keeps only a quiet run:
python benches/cluster/timed.py NAME RECORDS.jsonl [--reset DIR [--seed-from SRC]] -- CMD…

Waits until the CPUs have been idle for 20 s (under 10 % busy in every 2-s sample; at most
$QUIET_MAX s, default 1800), runs CMD, and
compares the CPU time the whole machine spent during it (/proc/stat) with what CMD and every
descendant it reaped spent (wait4's rusage). When other work took more than --max-foreign CPU
seconds (default 3) the step is run again (--reset empties DIR first and copies SRC's files in),
up to --attempts ($TIMED_ATTEMPTS, default 6) times. Appends {name, wall, own_cpu, foreign_cpu, attempts} to RECORDS."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time

TICK = os.sysconf("SC_CLK_TCK")


def cpu() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine so far."""
    v = list(map(int, open("/proc/stat").readline().split()[1:]))
    total = sum(v[:8]) / TICK
    return total - (v[3] + v[4]) / TICK, total


def busy_fraction(seconds: float = 2.0) -> float:
    b0, t0 = cpu()
    time.sleep(seconds)
    b1, t1 = cpu()
    return (b1 - b0) / max(t1 - t0, 1e-9)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("name")
    ap.add_argument("records")
    ap.add_argument("--reset")
    ap.add_argument("--seed-from")
    ap.add_argument("--max-foreign", type=float, default=3.0)
    ap.add_argument("--attempts", type=int, default=int(os.environ.get("TIMED_ATTEMPTS", 6)))
    if "--" not in sys.argv:
        ap.error("give the command after --")
    i = sys.argv.index("--")
    a = ap.parse_args(sys.argv[1:i])
    cmd = sys.argv[i + 1:]
    rec = None
    for attempt in range(1, a.attempts + 1):
        deadline = time.monotonic() + float(os.environ.get("QUIET_MAX", 1800))
        quiet_since = time.monotonic()
        while time.monotonic() - quiet_since < 20 and time.monotonic() < deadline:
            if busy_fraction() > 0.10:
                quiet_since = time.monotonic()
        if a.reset:
            shutil.rmtree(a.reset, ignore_errors=True)
            if a.seed_from:
                shutil.copytree(a.seed_from, a.reset)
        b0, _ = cpu()
        w0 = time.monotonic()
        p = subprocess.Popen(cmd)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.monotonic() - w0
        b1, _ = cpu()
        own = ru.ru_utime + ru.ru_stime
        foreign = max(0.0, (b1 - b0) - own)
        code = os.waitstatus_to_exitcode(status)
        rec = {"name": a.name, "wall": wall, "own_cpu": own, "foreign_cpu": foreign,
               "attempts": attempt, "exit": code}
        print(f"timed {a.name}: {wall:.1f} s wall, {own:.1f} s CPU own, {foreign:.1f} s "
              f"foreign (attempt {attempt})", file=sys.stderr, flush=True)
        if code != 0:
            break
        if foreign <= a.max_foreign:
            break
    with open(a.records, "a") as f:
        f.write(json.dumps(rec) + "\n")
    return rec["exit"]


if __name__ == "__main__":
    sys.exit(main())
