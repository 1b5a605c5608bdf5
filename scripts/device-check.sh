#!/usr/bin/env bash
# The check to run once on a machine with a real GPU (issue 14, item 7), within 8 minutes:
# builds, runs the element-kernel throughput bench on the real adapter (f64 and f32 against
# the CPU element loop) and a 20-step GPU-vs-CPU run of the perturbed sphere, and writes one
# JSON, $OUT/device-check.json (or ./device-check.json): adapter, throughput table, and the
# largest relative difference between the two runs' diagnostics.
#   bash scripts/device-check.sh            (FDS_GPU_ADAPTER=NAME picks an adapter)
# The README's GPU table comes from this file.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-.}
mkdir -p "$out"
start=$(date +%s)
log() { echo "[device-check $(( $(date +%s) - start )) s] $*"; }

log "build"
cargo build --release --bin fds-gpu --bench kernels 2>&1 | tail -2

log "kernel bench (icosphere levels ${FDS_BENCH_LEVELS:=3,4,5})"
export FDS_BENCH_LEVELS
timeout 300 cargo bench --bench kernels -- --warm-up-time 1 --measurement-time 2 2>&1 | tail -25 || log "kernel bench failed or timed out"

log "20-step runs, GPU and CPU element loop"
bin=target/release/fds-gpu
runs=$(mktemp -d)
adapter_args=()
[ -n "${FDS_GPU_ADAPTER:-}" ] && adapter_args=(--adapter "$FDS_GPU_ADAPTER")
for backend in gpu cpu; do
  timeout 120 "$bin" run --scenario perturbed-sphere --mesh perturbed-sphere:3 --steps 20 \
    --no-vtu --quiet --backend "$backend" --precision f64 "${adapter_args[@]}" \
    --out "$runs/$backend" >"$runs/$backend.log" 2>&1 || log "$backend run failed: $(tail -2 "$runs/$backend.log")"
done

python3 - "$out/device-check.json" "$runs" target/bench-report/kernels.json <<'PY'
import csv, json, os, sys
dest, runs, bench = sys.argv[1:4]
def summary(b):
    p = os.path.join(runs, b, "summary.json")
    return json.load(open(p)) if os.path.exists(p) else None
def rows(b):
    p = os.path.join(runs, b, "diagnostics.csv")
    if not os.path.exists(p):
        return None
    with open(p) as f:
        r = list(csv.reader(f))
    return r[0], r[1:]
gpu, cpu = summary("gpu"), summary("cpu")
worst = None
a, b = rows("gpu"), rows("cpu")
if a and b and a[0] == b[0]:
    worst = 0.0
    for j, name in enumerate(a[0]):
        if name == "wall_s" or name.startswith("t_"):
            continue
        for x, y in zip(a[1], b[1]):
            x, y = float(x[j]), float(y[j])
            worst = max(worst, abs(x - y) / max(abs(x), abs(y), 1e-5))
report = {
    "adapter": gpu.get("adapter") if gpu else None,
    "gpu_run": {k: gpu.get(k) for k in ("status", "backend", "precision", "adapter", "wall_seconds", "seconds")} if gpu else None,
    "cpu_run": {k: cpu.get(k) for k in ("status", "backend", "wall_seconds", "seconds")} if cpu else None,
    "max_relative_difference_gpu_vs_cpu": worst,
    "kernel_throughput": json.load(open(bench)) if os.path.exists(bench) else None,
}
json.dump(report, open(dest, "w"), indent=2)
print(json.dumps({k: report[k] for k in ("adapter", "max_relative_difference_gpu_vs_cpu")}))
PY
log "wrote $out/device-check.json"
