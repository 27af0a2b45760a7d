#!/bin/bash
# The cluster driver's measurements in BENCHMARKS.md ("Past one machine"; never run by CI,
# ≈ 20 min on 2 cores when the machine is otherwise idle):
#   benches/cluster/measure.sh [OUT_DIR]      (default out/cluster-bench)
# Every timed step goes through benches/cluster/timed.py: it waits for 20 s of idle CPUs, and
# runs the step again when other work on the machine took more than 3 CPU seconds during it.
# QUIET_MAX, TIMED_ATTEMPTS: see timed.py; ROUNDS (default 2) of step 1.
# 1. in ROUNDS alternating rounds, a 4-part reference (two-rooms 512², 4 × 64 spp) and a 12-run
#    race (glass-egg 256², pt/om/vb+ab/vc+ab × seeds 1–3, 5 s each, against a reference made
#    beforehand), each run by the driver in one process (--serial, glimpse -t 2) and on a
#    LocalCluster of two workers (glimpse -t 1 each), from an empty output directory;
# 2. the combine's cost: `glimpse reference --combine` of 2, 4 and 8 two-rooms 512² parts;
# 3. the per-task times of the results run (cluster/plans/results.toml) at reduced reference
#    samples (64 spp; the sample count's cost is measured in 4.), without the time-limited runs;
# 4. per scene, the reference time at 16 and 64 spp (its cost per sample).
# Then benches/cluster/table.py prints the table, the estimate's inputs and the estimate.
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
REC=$OUT/timed.jsonl
timed() { "$PY" benches/cluster/timed.py "$@"; }
drive() { echo "$PY" -m glimpse_cluster run "$@" --glimpse "$G" --no-report; }

cat > "$OUT/plans/ref4.toml" <<'TOML'
[[reference]]
scene = "two-rooms"
spp = 64
seeds = [1000003, 1000004, 1000005, 1000006]
TOML
cat > "$OUT/plans/race-ref.toml" <<'TOML'
[[reference]]
scene = "glass-egg"
resolution = "256x256"
spp = 64
TOML
cat "$OUT/plans/race-ref.toml" - > "$OUT/plans/race12.toml" <<'TOML'
[[runs]]
scenes = ["glass-egg"]
resolution = "256x256"
methods = ["pt", "om", "vb+ab", "vc+ab"]
seeds = [1, 2, 3]
time = 5
reference = true
TOML
# The race's reference, made once and copied in (not timed).
$(drive "$OUT/plans/race-ref.toml" --out "$OUT/race-ref" --serial --task-threads 2)

# 1. one process vs two local workers, alternating
for round in $(seq 1 "${ROUNDS:-2}"); do
  for mode in serial workers2; do
    case $mode in
      serial) flags=(--serial --task-threads 2) ;;
      workers2) flags=(--local-workers 2 --task-threads 1) ;;
    esac
    n=ref4-$mode-r$round
    timed "$n" "$REC" --reset "$OUT/$n" -- \
      $(drive "$OUT/plans/ref4.toml" --out "$OUT/$n" "${flags[@]}" --summary-json "$OUT/$n.json")
    n=race12-$mode-r$round
    timed "$n" "$REC" --reset "$OUT/$n" --seed-from "$OUT/race-ref" -- \
      $(drive "$OUT/plans/race12.toml" --out "$OUT/$n" "${flags[@]}" --summary-json "$OUT/$n.json")
  done
done

# 2. the combine's cost against the number of parts (parts of 1 spp: it does not depend on spp)
mkdir -p "$OUT/combine"
for s in $(seq 1 8); do
  "$G" -q reference two-rooms --spp 1 --seed "$s" -o "$OUT/combine/p$s.exr" > /dev/null
done
for n in 2 4 8; do
  parts=$(for s in $(seq 1 "$n"); do echo "$OUT/combine/p$s.exr"; done)
  timed "combine-$n" "$REC" -- "$G" -q reference two-rooms --combine $parts -o "$OUT/combine/c$n.exr"
done

# 3. the results run's other tasks, per task (one process, glimpse -t 2)
sed -e 's/^spp = 1024$/spp = 64/' -e 's/^spp = 512$/spp = 64/' cluster/plans/results.toml \
  | "$PY" -c 'import sys, re; t = sys.stdin.read(); print(re.sub(r"(?ms)^# 2\..*?(?=^# 3\.)", "", t))' \
  > "$OUT/plans/results-lite.toml"
timed results-lite "$REC" --reset "$OUT/results-lite" --max-foreign 10 -- \
  $(drive "$OUT/plans/results-lite.toml" --out "$OUT/results-lite" --serial --task-threads 2 \
        --summary-json "$OUT/results-lite.json")

# 4. reference cost per sample, per scene at the results run's resolutions
mkdir -p "$OUT/spp"
for s in glass-egg cornell-bunny metal-ring two-rooms; do
  res=""; [ "$s" = glass-egg ] && res="--resolution 256x256"
  for spp in 16 64; do
    timed "spp-$s-$spp" "$REC" -- "$G" -q reference "$s" $res --spp "$spp" -t 2 \
      -o "$OUT/spp/$s.$spp.exr"
  done
done
"$PY" benches/cluster/table.py "$OUT"
