"""Markdown tables of a benches/results/run.sh output directory: python3 tables.py OUT_DIR."""
import collections, csv, glob, json, os, re, statistics, sys

OUT = sys.argv[1] if len(sys.argv) > 1 else "out/results"
SCENES = ["glass-egg", "cornell-bunny", "metal-ring", "two-rooms"]
STAGES = ["Prepare", "ShootPhotons", "Estimate", "Segment", "Components", "Prioritise"]


def formed(txt):
    m = re.search(r"^components: (\d+) formed", open(txt).read(), re.M)
    return m.group(1) if m else "?"


def log(path):
    rows = list(csv.DictReader(open(path)))
    num = lambda r, k: float(r[k]) if r.get(k) not in (None, "") else None
    return [(r["step"], float(r["seconds"]), num(r, "flip"), num(r, "relmse"), r["component"]) for r in rows]


print("### Preprocessing per system (seconds, median of 3 runs)\n")
print("| scene | method | scene + BVH | photons | estimate | segmentation | components + priorities | total | components |")
print("|---|---|---|---|---|---|---|---|---|")
for s in SCENES:
    for m in ["om", "vb", "vb+ab", "vc+ab"]:
        runs = []
        for f in sorted(glob.glob(f"{OUT}/pre/run*/{s}.{m}.json")):
            per = collections.defaultdict(float)
            for sy in json.load(open(f))["systems"]:
                per[sy["stage"]] += sy["seconds"]
            runs.append(per)
        if not runs:
            continue
        med = {st: statistics.median(r[st] for r in runs) for st in STAGES}
        total = statistics.median(sum(r[st] for st in STAGES) for r in runs)
        print(f"| {s} | {m.upper()} | {med['Prepare']:.3f} | {med['ShootPhotons']:.3f} | {med['Estimate']:.3f} "
              f"| {med['Segment']:.3f} | {med['Components'] + med['Prioritise']:.3f} | **{total:.2f}** "
              f"| {formed(f'{OUT}/pre/run1/{s}.{m}.txt')} |")

print("\n### Error against time (HDR-FLIP / relMSE against the 1024-spp reference)\n")
print("| scene | method | first image: s, FLIP, relMSE | FLIP ≤ 0.10 at | FLIP ≤ 0.07 at | last image: s, FLIP, relMSE | components rendered |")
print("|---|---|---|---|---|---|---|")
for s in SCENES:
    for m in ["pt", "pt+oidn", "om", "vb+ab", "vc+ab"]:
        f = f"{OUT}/runs/{s}/{m}/{m}.csv"
        if not os.path.exists(f):
            continue
        rows = [r for r in log(f) if r[2] is not None]
        steps = [r for r in rows if r[0] != "final"]
        first, last = steps[0], rows[-1]
        def reach(x):
            hit = next((r for r in steps if r[2] <= x), None)
            return f"{hit[1]:.1f} s" if hit else "—"
        comps = "—"
        if not m.startswith("pt"):
            done = [r[4] for r in log(f) if r[0] not in ("0", "final")]
            formed_n = formed(f"{OUT}/pre/run1/{s}.{m}.txt")
            status = collections.Counter(c.split(" ")[-1] for c in done)
            comps = f"{len(done)} of {formed_n} (" + ", ".join(f"{n} {k}" for k, n in sorted(status.items())) + ")"
        print(f"| {s} | {m.upper()} | {first[1]:.2f} s, {first[2]:.3f}, {first[3]:.3f} | {reach(0.10)} | {reach(0.07)} "
              f"| {last[1]:.1f} s, {last[2]:.3f}, {last[3]:.3f} | {comps} |")

print("\n### The approximation at step 0 (VC+AB)\n")
print("| scene | approximation | FLIP | relMSE | memory / time |")
print("|---|---|---|---|---|")
for s in SCENES:
    for a in ["uniform", "photon", "lean"]:
        f = f"{OUT}/approx/{s}/{a}.csv"
        if not os.path.exists(f):
            continue
        r0 = log(f)[0]
        note = ""
        t = f"{OUT}/approx/{s}/{a}.txt"
        if os.path.exists(t):
            m = re.search(r"photon approximation \([^)]*\): (.*)$", open(t).read(), re.M)
            note = m.group(1) if m else ""
        print(f"| {s} | {a} | {r0[2]:.3f} | {r0[3]:.3f} | {note} |")
