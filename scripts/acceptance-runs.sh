#!/usr/bin/env bash
# The four short runs that pin the time step's diagnostics (a refactor must leave them
# equal to 1e-9 relative; two runs of one binary must be bit-identical):
#   scripts/acceptance-runs.sh BINARY OUTDIR [EXTRA RUN ARGS]
# then compare two OUTDIRs with scripts/compare-diagnostics.py.
set -euo pipefail
bin=${1:?binary}; out=${2:?output directory}; shift 2
# Extra arguments (e.g. --solver faer) go to every run.
extra=("$@")
mkdir -p "$out"
run() { local name=$1; shift; "$bin" run --quiet --no-vtu --out "$out/$name" "$@" "${extra[@]}" >"$out/$name.log" 2>&1 || { echo "$name failed"; tail "$out/$name.log"; exit 1; }; }
run killing --scenario killing --mesh sphere:2 --order 2 --tau 0.02 --steps 20
run perturbed-k3 --scenario perturbed-sphere --mesh perturbed-sphere:2 --order 3 --tau 1e-3 --steps 10
run bunny1500 --scenario bunny --mesh bunny:1500 --order 2 --tau 1e-5 --steps 5
run lavapipe --scenario perturbed-sphere --mesh perturbed-sphere:1 --order 2 --steps 5 --backend gpu --adapter llvmpipe --precision f64
echo "runs in $out"
