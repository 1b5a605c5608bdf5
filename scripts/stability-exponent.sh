#!/usr/bin/env bash
# The stability map's h-exponent (docs/results/stability.md, "The exponent"): the largest
# stable τ/h³ at Re = 1, Be = 2 (the scenes' values) on perturbed-sphere levels 1–3, each
# run judged over at least 40 steps, with the adaptive runs' rate form (D = 100) and with
# the paper's (K). If the limit scales as h³, the largest stable τ/h³ is the same on every
# level; as h^p, it changes by 2^(p−3) per level.
# Usage: bash scripts/stability-exponent.sh [OUT] [LEVELS]   (about 10 min on 2 cores)
set -euo pipefail
out=${1:-runs/stability-exponent}
levels=${2:-1 2 3}
bin=${FDS_GPU:-target/release/fds-gpu}
grid=0.3,1,2,3,4,6,8,12,16
mkdir -p "$out"
for form in rate K; do
  for l in $levels; do
    extra=()
    [ "$form" = rate ] && extra=(--mesh-diffusivity 100)
    "$bin" study stability --mesh "perturbed-sphere:$l" --re 1 --be 2 \
      --tau-over-h3 "$grid" --steps-min 40 "${extra[@]}" \
      --out "$out/$form-l$l" > "$out/$form-l$l.log" 2>&1
    tail -n +1 "$out/$form-l$l/stability.csv"
  done
done
