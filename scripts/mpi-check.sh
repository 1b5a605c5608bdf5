#!/usr/bin/env bash
# The MPI build against the sequential one, and its cost per rank (docs/results/mpi.md):
#
#   scripts/mpi-check.sh OUTDIR [equality|measure|growth|all]
#
# equality: np = 1, 2, 4 (oversubscribed) against the sequential build on perturbed-sphere:2
#   (20 steps, k = 2 and k = 3) and bunny:5k (5 steps), each compared with
#   scripts/compare-diagnostics.py at 1e-9 relative;
# measure: bunny:20k at k = 2 and bunny:5k at k = 3, the sequential build and np = 1, 2, 3 steps
#   each: wall
#   seconds per step, the phase split and the peak resident memory of every rank
#   (/usr/bin/time -f %M per process);
# growth: one step of bunny:1500, 5k, 20k at k = 2 and bunny:500, 1500, 5k at k = 3 on one
#   rank: unknowns, entries of the factors and flops (MUMPS's INFOG(29), RINFOG(3)), the
#   input of the estimate for the paper's bunny (scripts/mpi-estimate.py).
# Needs both binaries: cargo build --release && cargo build --release --features mpi --bin fds-gpu-mpi
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?output directory}; what=${2:-all}
seq=target/release/fds-gpu
mpi=target/release/fds-gpu-mpi
[ -x "$seq" ] && [ -x "$mpi" ] || { echo "build both binaries first (see the header)"; exit 1; }
mkdir -p "$out"
mpirun_() { mpirun --allow-run-as-root --oversubscribe -np "$@"; }
runargs() { echo --quiet --no-vtu; }

equality() {
  local fail=0
  for case in "ps2-k2|--scenario perturbed-sphere --mesh perturbed-sphere:2 --order 2 --steps 20" \
              "ps2-k3|--scenario perturbed-sphere --mesh perturbed-sphere:2 --order 3 --steps 20" \
              "bunny5k|--scenario bunny --mesh bunny:5k --order 2 --steps 5"; do
    name=${case%%|*}; args=${case#*|}
    # shellcheck disable=SC2086
    "$seq" $args $(runargs) --out "$out/eq/$name-seq"
    for np in 1 2 4; do
      # shellcheck disable=SC2086
      mpirun_ "$np" "$mpi" $args $(runargs) --out "$out/eq/$name-np$np"
      echo "== $name np = $np"
      python3 scripts/compare-diagnostics.py "$out/eq/$name-seq" "$out/eq/$name-np$np" --rel 1e-9 || fail=1
    done
  done
  return $fail
}

measure() {
  printf '%-14s %3s %8s %10s %10s %10s %s\n' case np s/step factor/step solve/step asm/step "peak RSS per rank (GiB)"
  for case in "bunny20k-k2|--scenario bunny --mesh bunny:20k --order 2 --steps 3" \
              "bunny5k-k3|--scenario bunny --mesh bunny:5k --order 3 --steps 3"; do
    name=${case%%|*}; args=${case#*|}
    for np in seq 1 2; do
      d="$out/measure/$name-np$np"; mkdir -p "$d"
      # %M: the process's maximum resident set in KB, one line per rank. "seq": the
      # sequential build outside mpirun (OpenBLAS may use both cores there; mpirun binds
      # each rank of np <= 2 to one core).
      if [ "$np" = seq ]; then
        # shellcheck disable=SC2086
        /usr/bin/time -f "rss_kb %M" -a -o "$d/rss.txt" "$seq" $args $(runargs) --out "$d"
      else
        # shellcheck disable=SC2086
        mpirun_ "$np" /usr/bin/time -f "rss_kb %M" -a -o "$d/rss.txt" "$mpi" $args $(runargs) --out "$d"
      fi
      python3 - "$d" "$name" "$np" <<'EOF'
import json, sys
d, name, np = sys.argv[1:]
s = json.load(open(f"{d}/summary.json"))
n = s["steps"]; sec = s["seconds"]
rss = sorted((int(l.split()[1]) for l in open(f"{d}/rss.txt") if l.startswith("rss_kb")), reverse=True)
print(f"{name:14s} {np:>3s} {s['wall_seconds']/n:8.2f} {sec['factorization']/n:10.2f} {sec['solve']/n:10.2f} {sec['assembly']/n:10.2f} "
      + " ".join(f"{r/1048576:.2f}" for r in rss)
      + f"   (dofs {s['dofs']}, MUMPS total {s['mumps_factors']['memory_mb']} MB, largest rank {s['mumps_factors']['max_rank_memory_mb']} MB)")
EOF
    done
  done
}

growth() {
  {
  echo "k,mesh,triangles,nodes,dofs,entries,flops,memory_mb"
  for k in 2 3; do
    if [ "$k" = 2 ]; then meshes="1500 5k 20k"; else meshes="500 1500 5k"; fi
    for m in $meshes; do
      d="$out/growth/k$k-$m"
      "$seq" --scenario bunny --mesh "bunny:$m" --order "$k" --steps 1 $(runargs) --out "$d"
      python3 -c "
import json; s = json.load(open('$d/summary.json')); f = s['mumps_factors']
print(f\"$k,bunny:$m,{s['triangles']},{s['nodes']},{s['dofs']},{f['entries']},{f['flops']:.6e},{f['memory_mb']}\")"
    done
  done
  } | tee "$out/growth.csv"
}

case $what in
  equality) equality ;;
  measure) measure | tee "$out/measure.txt" ;;
  growth) growth ;;
  all) equality; measure | tee "$out/measure.txt"; growth ;;
  *) echo "unknown part '$what'"; exit 1 ;;
esac
