#!/bin/bash
# Regenerates the figures of RESULTS.md (never run by CI; ~35 min on a 2-core machine):
#   benches/results/run.sh [OUT_DIR]        (default out/results)
# 1. a converged reference per scene (`glimpse reference`, 1024 spp path traced, plus as many
#    light-traced particles for the point-light caustics the path tracer cannot sample;
#    `--no-light-trace` gives the path-traced-only reference of earlier results),
# 2. error against time for progressive path tracing, OM, VB+AB and VC+AB (RUN_SECONDS each),
#    and progressive path tracing denoised by OIDN at every pass (benches/oidn, if installed),
# 3. preprocessing per system for OM, VB, VB+AB, VC+AB (three runs each, stopped after the
#    first component, `--stats-json`),
# 4. the step-0 approximation's error for the uniform, photon (thesis) and lean approximations,
# 5. the D/k sweep of the adaptive grid (benches/results/sweep.sh, 256², ~5 min),
# 6. `glimpse report`: OUT/report.html (self-contained) and the generated part of RESULTS.md
#    (between its markers; the charts and contact sheets go to results/).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-out/results}
RUN_SECONDS=${RUN_SECONDS:-40}
cargo build --release --bin glimpse
G=$PWD/target/release/glimpse
SCENES="glass-egg cornell-bunny metal-ring two-rooms"
res() { [ "$1" = glass-egg ] && echo "--resolution 256x256" || true; }
mkdir -p "$OUT/ref"
for s in $SCENES; do
  [ -e "$OUT/ref/$s.exr" ] || $G reference "$s" $(res "$s") --spp 1024 -o "$OUT/ref/$s.exr"
done
for s in $SCENES; do
  for m in pt om vb+ab vc+ab; do
    mkdir -p "$OUT/runs/$s/$m"
    spp=""; [ "$m" = pt ] && spp="--spp 1048576"   # pt runs for the time, not to its default spp
    $G render "$s" $(res "$s") --method "$m" $spp --time "$RUN_SECONDS" --reference "$OUT/ref/$s.exr" \
      -o "$OUT/runs/$s/$m/$m.exr" 2> "$OUT/runs/$s/$m/summary.txt"
  done
  if python3 -c "import pyoidn, mitsuba" 2>/dev/null; then   # the OIDN peer (pip install pyoidn mitsuba)
    mkdir -p "$OUT/runs/$s/pt+oidn"
    GLIMPSE=$G python3 benches/oidn/denoise_pt.py "$OUT/runs/$s/pt/pt.csv" "$OUT/ref/$s.exr" \
      -o "$OUT/runs/$s/pt+oidn/pt+oidn.csv" > "$OUT/runs/$s/pt+oidn/summary.txt"
  fi
done
for r in 1 2 3; do
  for s in $SCENES; do
    for m in om vb vb+ab vc+ab; do
      mkdir -p "$OUT/pre/run$r"
      $G render "$s" $(res "$s") --method "$m" --time 0.001 --no-intermediates \
        -o "$OUT/pre/run$r/$s.$m.exr" --stats-json "$OUT/pre/run$r/$s.$m.json" \
        2> "$OUT/pre/run$r/$s.$m.txt"
    done
  done
done
for s in $SCENES; do
  for a in uniform photon lean; do
    mkdir -p "$OUT/approx/$s"
    $G render "$s" $(res "$s") --method vc+ab --approximation "$a" --time 0.001 -v \
      --reference "$OUT/ref/$s.exr" -o "$OUT/approx/$s/$a.exr" 2> "$OUT/approx/$s/$a.txt"
  done
done
GLIMPSE=$G benches/results/sweep.sh "$OUT"
$G report "$OUT" -o "$OUT/report.html" --markdown RESULTS.md --md-images results \
  --title "glimpse: results for the four scenes" --flip 0.1,0.07
