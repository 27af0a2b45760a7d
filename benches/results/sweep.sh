#!/bin/bash
# The adaptive grid's overlap D and the photon count k against the estimate's error (never run
# by CI): for the four scenes, `glimpse bench estimate` with D ∈ {0.95, 0.85, 0.75, 0.6, 0.5}
# and k ∈ {40, 80, 160, 320}, then per scene `glimpse chart sweep`: analysis seconds against
# the relative L1 error against the full estimate (what the grid costs) and against the
# reference's light-path-type layers (what k and D cost together).
#   benches/results/sweep.sh [OUT_DIR]       (default out/results; writes OUT/sweep, OUT/ref-lpt)
# RES (default 256x256), SPP (reference samples, default 512), THREADS (default 2).
# `glimpse report OUT` includes the charts (and run.sh's RESULTS.md with them).
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-out/results}
RES=${RES:-256x256}
SPP=${SPP:-512}
THREADS=${THREADS:-2}
G=${GLIMPSE:-}
if [ -z "$G" ]; then cargo build --release --bin glimpse; G=$PWD/target/release/glimpse; fi
SCENES="glass-egg cornell-bunny metal-ring two-rooms"
mkdir -p "$OUT/ref-lpt" "$OUT/sweep"
for s in $SCENES; do
  # bench estimate reads the reference's lpt.<type> layers.
  [ -e "$OUT/ref-lpt/$s.exr" ] || $G reference "$s" --resolution "$RES" --spp "$SPP" --aov lpt \
    --threads "$THREADS" -o "$OUT/ref-lpt/$s.exr"
  for k in 40 80 160 320; do
    $G bench estimate "$s" --resolution "$RES" --threads "$THREADS" --k "$k" \
      --reference "$OUT/ref-lpt/$s.exr" --overlaps 0.95,0.85,0.75,0.6,0.5 \
      --csv "$OUT/sweep/$s.k$k.csv" > "$OUT/sweep/$s.k$k.md"
  done
  $G chart sweep "$OUT"/sweep/$s.k{40,80,160,320}.csv --series k --label overlap --y rel_l1,ref_l1 \
    --x-title "analysis time [s] (photons + estimate + segmentation; points: overlap D)" \
    --y-title "rel. L1 vs the full estimate" --y-title "rel. L1 vs the reference" \
    --title "$s: overlap D and k ($RES)" -o "$OUT/sweep/$s.sweep"
done
