#!/bin/bash
# The cluster driver's measurements in BENCHMARKS.md ("Past one machine"; never run by CI,
# ≈ 15 min on 2 cores):
#   benches/cluster/measure.sh [OUT_DIR]      (default out/cluster-bench)
# Before each timed step it waits until the machine is quiet (under 10 % of the CPUs busy over
# 2 s; at most QUIET_WAIT seconds, default 900) and logs the busy fraction before and after.
# 1. in two alternating rounds, a 4-part reference (two-rooms 512², 4 × 64 spp) and a 12-run race (glass-egg 256²,
#    pt/om/vb+ab/vc+ab × seeds 1–3, 5 s each, against a reference made beforehand), each run by
#    the driver in one process (--serial, glimpse -t 2) and on a LocalCluster of two workers
#    (glimpse -t 1 each), from an empty output directory;
# 2. the combine's cost: `glimpse reference --combine` of 2, 4 and 8 two-rooms 512² parts;
# 3. the per-task times of the results run (cluster/plans/results.toml) at reduced reference
#    samples (64 spp; the sample count's cost is measured in 4.), without the time-limited runs;
# 4. per scene, the reference time at 16 and 64 spp (its cost per sample).
# Then benches/cluster/table.py prints the table and the estimate's inputs.
# GLIMPSE: the binary (default: cargo build --release). PYTHON: a Python with
# cluster/requirements.txt (default: target/cluster-venv/bin/python, as .ci/run makes it).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-out/cluster-bench}
G=${GLIMPSE:-}
if [ -z "$G" ]; then cargo build --release --bin glimpse; G=$PWD/target/release/glimpse; fi
PY=${PYTHON:-$PWD/target/cluster-venv/bin/python}
export PYTHONPATH=$PWD/cluster
rm -rf "$OUT"; mkdir -p "$OUT/plans"
drive() { "$PY" -m glimpse_cluster run "$@" --glimpse "$G" --no-report; }
busy() {  # fraction of the CPUs busy over 2 s
  "$PY" -c 'import time
def s():
    v = list(map(int, open("/proc/stat").readline().split()[1:]))
    return sum(v), v[3] + v[4]
a, i = s(); time.sleep(2); b, j = s(); print(f"{1 - (j - i) / (b - a):.2f}")'
}
quiet() {  # wait for a quiet machine; log what it was
  local t0=$SECONDS b
  while b=$(busy); [ "$(echo "$b > 0.10" | bc)" = 1 ] && [ $((SECONDS - t0)) -lt "${QUIET_WAIT:-900}" ]; do
    sleep 5
  done
  echo "$1: busy $b before (waited $((SECONDS - t0)) s)" >> "$OUT/load.txt"
}
after() { echo "$1: busy $(busy) after" >> "$OUT/load.txt"; }

cat > "$OUT/plans/ref4.toml" <<'TOML'
[[reference]]
scene = "two-rooms"
spp = 64
seeds = [1000003, 1000004, 1000005, 1000006]
TOML
cat > "$OUT/plans/race12.toml" <<'TOML'
[resolution]
glass-egg = "256x256"
[[reference]]
scene = "glass-egg"
spp = 64
[[runs]]
scenes = ["glass-egg"]
methods = ["pt", "om", "vb+ab", "vc+ab"]
seeds = [1, 2, 3]
time = 5
reference = true
TOML
# The race's reference, made once and copied in (not timed).
drive "$OUT/plans/race12.toml" --out "$OUT/race-ref" --serial --task-threads 2 2>/dev/null || true
rm -rf "$OUT/race-ref/runs"
"$PY" -m glimpse_cluster status "$OUT/plans/race12.toml" --out "$OUT/race-ref" | tail -1

# 1. one process vs two local workers, alternating
for round in 1 2; do
  for mode in serial workers2; do
    case $mode in
      serial) flags=(--serial --task-threads 2) ;;
      workers2) flags=(--local-workers 2 --task-threads 1) ;;
    esac
    quiet "ref4-$mode-r$round"
    drive "$OUT/plans/ref4.toml" --out "$OUT/ref4-$mode-r$round" "${flags[@]}" \
      --summary-json "$OUT/ref4-$mode-r$round.json"
    after "ref4-$mode-r$round"
    mkdir -p "$OUT/race12-$mode-r$round"; cp -r "$OUT/race-ref/ref" "$OUT/race12-$mode-r$round/"
    quiet "race12-$mode-r$round"
    drive "$OUT/plans/race12.toml" --out "$OUT/race12-$mode-r$round" "${flags[@]}" \
      --summary-json "$OUT/race12-$mode-r$round.json"
    after "race12-$mode-r$round"
  done
done

# 2. the combine's cost: `glimpse reference --combine` of 2, 4 and 8 two-rooms 512² parts;
# 3. the per-task times of the results run (cluster/plans/results.toml) at reduced reference
#    samples (64 spp; the sample count's cost is measured in 4.), without the time-limited runs;
# 4. per scene, the reference time at 16 and 64 spp (its cost per sample).
# Then benches/cluster/table.py prints the table and the estimate's inputs.
# GLIMPSE: the binary (default: cargo build --release). PYTHON: a Python with
# cluster/requirements.txt (default: target/cluster-venv/bin/python, as .ci/run makes it).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-out/cluster-bench}
G=${GLIMPSE:-}
if [ -z "$G" ]; then cargo build --release --bin glimpse; G=$PWD/target/release/glimpse; fi
PY=${PYTHON:-$PWD/target/cluster-venv/bin/python}
export PYTHONPATH=$PWD/cluster
rm -rf "$OUT"; mkdir -p "$OUT/plans"
drive() { "$PY" -m glimpse_cluster run "$@" --glimpse "$G" --no-report; }
busy() {  # fraction of the CPUs busy over 2 s
  "$PY" -c 'import time
def s():
    v = list(map(int, open("/proc/stat").readline().split()[1:]))
    return sum(v), v[3] + v[4]
a, i = s(); time.sleep(2); b, j = s(); print(f"{1 - (j - i) / (b - a):.2f}")'
}
quiet() {  # wait for a quiet machine; log what it was
  local t0=$SECONDS b
  while b=$(busy); [ "$(echo "$b > 0.10" | bc)" = 1 ] && [ $((SECONDS - t0)) -lt "${QUIET_WAIT:-900}" ]; do
    sleep 5
  done
  echo "$1: busy $b before (waited $((SECONDS - t0)) s)" >> "$OUT/load.txt"
}
after() { echo "$1: busy $(busy) after" >> "$OUT/load.txt"; }

cat > "$OUT/plans/ref4.toml" <<'TOML'
[[reference]]
scene = "two-rooms"
spp = 64
seeds = [1000003, 1000004, 1000005, 1000006]
TOML
cat > "$OUT/plans/race12.toml" <<'TOML'
[resolution]
glass-egg = "256x256"
[[reference]]
scene = "glass-egg"
spp = 64
[[runs]]
scenes = ["glass-egg"]
methods = ["pt", "om", "vb+ab", "vc+ab"]
seeds = [1, 2, 3]
time = 5
reference = true
TOML
# The race's reference, made once and copied in (not timed).
drive "$OUT/plans/race12.toml" --out "$OUT/race-ref" --serial --task-threads 2 2>/dev/null || true
rm -rf "$OUT/race-ref/runs"
"$PY" -m glimpse_cluster status "$OUT/plans/race12.toml" --out "$OUT/race-ref" | tail -1

# 1. one process vs two local workers
for mode in serial workers2; do
  case $mode in
    serial) flags=(--serial --task-threads 2) ;;
    workers2) flags=(--local-workers 2 --task-threads 1) ;;
  esac
  drive "$OUT/plans/ref4.toml" --out "$OUT/ref4-$mode" "${flags[@]}" \
    --summary-json "$OUT/ref4-$mode.json"
  mkdir -p "$OUT/race12-$mode"; cp -r "$OUT/race-ref/ref" "$OUT/race12-$mode/"
  drive "$OUT/plans/race12.toml" --out "$OUT/race12-$mode" "${flags[@]}" \
    --summary-json "$OUT/race12-$mode.json"
done

# 2. the combine's cost against the number of parts (parts of 1 spp: it does not depend on spp)
mkdir -p "$OUT/combine"
for s in $(seq 1 8); do
  "$G" -q reference two-rooms --spp 1 --seed "$s" -o "$OUT/combine/p$s.exr" > /dev/null
done
: > "$OUT/combine/times.txt"
for n in 2 4 8; do
  parts=$(for s in $(seq 1 "$n"); do echo "$OUT/combine/p$s.exr"; done)
  quiet "combine-$n"
  t0=$(date +%s.%N)
  "$G" -q reference two-rooms --combine $parts -o "$OUT/combine/c$n.exr" > /dev/null
  t1=$(date +%s.%N)
  echo "$n $(echo "$t1 - $t0" | bc) $(stat -c %s "$OUT/combine/p1.exr")" >> "$OUT/combine/times.txt"
done

# 3. the results run's other tasks, per task (one process, glimpse -t 2)
sed -e 's/^spp = 1024$/spp = 64/' -e 's/^spp = 512$/spp = 64/' cluster/plans/results.toml \
  | "$PY" -c 'import sys, re; t = sys.stdin.read(); print(re.sub(r"(?ms)^# 2\..*?(?=^# 3\.)", "", t))' \
  > "$OUT/plans/results-lite.toml"
quiet results-lite
drive "$OUT/plans/results-lite.toml" --out "$OUT/results-lite" --serial --task-threads 2 \
  --summary-json "$OUT/results-lite.json"
after results-lite

# 4. reference cost per sample, per scene at the results run's resolutions
: > "$OUT/spp.txt"
for s in glass-egg cornell-bunny metal-ring two-rooms; do
  res=""; [ "$s" = glass-egg ] && res="--resolution 256x256"
  for spp in 16 64; do
    quiet "spp-$s-$spp"
    t0=$(date +%s.%N)
    "$G" -q reference "$s" $res --spp "$spp" -t 2 -o "$OUT/spp/$s.$spp.exr" > /dev/null
    t1=$(date +%s.%N)
    echo "$s $spp $(echo "$t1 - $t0" | bc)" >> "$OUT/spp.txt"
  done
done
"$PY" benches/cluster/table.py "$OUT"
