#!/usr/bin/env python3
"""Memory per rank and time per step of the paper's bunny (bunny:70k, k = 3) on np ranks,
extrapolated from what scripts/mpi-check.sh measured here:

    python3 scripts/mpi-estimate.py OUTDIR [--np 16 64]

OUTDIR holds growth.csv (one step of bunny:1500, 5k, 20k at k = 2 and 500, 1500, 5k at
k = 3 on one rank) and measure/ (bunny 5k at k = 3 on np = 1 and 2). The model:

- unknowns of bunny:70k at k = 3: the P_3 nodes (fds-gpu mesh-info bunny:70k --order 3)
  times the dofs per node of the k = 3 runs (constant: the layout is per node);
- entries of the factors and flops: power laws c * n^a fitted by least squares on the
  k = 3 points (nested dissection of a surface mesh predicts a ~ 1 + log term, flops
  ~ n^1.5), extrapolated to the 70k unknowns;
- MUMPS memory: MB per factor entry of the k = 3 runs (INFOG(22)/INFOG(29)), times the
  growth of the total over the ranks and the imbalance max/mean measured from np = 1 to 2;
- rank 0's extra (the mesh, the assembled matrix, the Rust-side copies, the diagnostics):
  its peak RSS at np = 2 less the largest MUMPS share, scaled with the unknowns;
- factorization time: flops / (flop rate measured at np = 1) / (np * parallel efficiency
  measured at np = 2); the other phases (assembly, solve, output) as measured at np = 1,
  scaled with the unknowns; the assembly stays on rank 0 and does not shrink with np.
Only np <= 2 is measured (a 2-core machine): the efficiency beyond is an assumption, held
at the np = 2 value, which overstates the speed-up of 64 ranks (communication grows).
"""
import csv, json, math, os, sys

P3_NODES_70K = 313787  # fds-gpu mesh-info bunny:70k --order 3
MB = 1e6 / 2**20  # MUMPS's MB (10^6 bytes) in MiB


def fit(xs, ys):
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    n = len(xs)
    mx, my = sum(lx) / n, sum(ly) / n
    a = sum((u - mx) * (v - my) for u, v in zip(lx, ly)) / sum((u - mx) ** 2 for u in lx)
    return a, math.exp(my - a * mx)


def main():
    args = sys.argv[1:]
    out = args[0]
    nps = [16, 64]
    if "--np" in args:
        nps = [int(x) for x in args[args.index("--np") + 1:]]
    rows = list(csv.DictReader(open(os.path.join(out, "growth.csv"))))
    k3 = [r for r in rows if r["k"] == "3"]
    n = [int(r["dofs"]) for r in k3]
    a_e, c_e = fit(n, [int(r["entries"]) for r in k3])
    a_f, c_f = fit(n, [float(r["flops"]) for r in k3])
    dofs_per_node = int(k3[-1]["dofs"]) / int(k3[-1]["nodes"])
    N = P3_NODES_70K * dofs_per_node
    entries = c_e * N ** a_e
    flops = c_f * N ** a_f
    mb_per_entry = float(k3[-1]["memory_mb"]) / int(k3[-1]["entries"])
    print("fits on k = 3 (bunny:500, 1500, 5k):")
    print(f"  entries ~ n^{a_e:.3f}, flops ~ n^{a_f:.3f}; k = 2 for comparison:", end="")
    k2 = [r for r in rows if r["k"] == "2"]
    if len(k2) >= 2:
        a2, _ = fit([int(r["dofs"]) for r in k2], [int(r["entries"]) for r in k2])
        b2, _ = fit([int(r["dofs"]) for r in k2], [float(r["flops"]) for r in k2])
        print(f" entries ~ n^{a2:.3f}, flops ~ n^{b2:.3f}")
    print(f"bunny:70k, k = 3: {N:.3e} unknowns, {entries:.3e} factor entries, {flops:.3e} flops,"
          f" MUMPS memory {entries * mb_per_entry * MB / 1024:.1f} GiB on one rank")

    def summary(name, np):
        d = os.path.join(out, "measure", f"{name}-np{np}")
        s = json.load(open(os.path.join(d, "summary.json")))
        rss = sorted((int(l.split()[1]) for l in open(os.path.join(d, "rss.txt"))
                      if l.startswith("rss_kb")), reverse=True)
        return s, rss

    s1, rss1 = summary("bunny5k-k3", 1)
    s2, rss2 = summary("bunny5k-k3", 2)
    m1 = s1["mumps_factors"]["memory_mb"]
    m2, m2max = s2["mumps_factors"]["memory_mb"], s2["mumps_factors"]["max_rank_memory_mb"]
    growth = m2 / m1 - 1  # extra total memory per added rank
    imbalance = m2max / (m2 / 2)
    # Rank 0's peak at np = 2 holds its MUMPS share (at most the largest rank's) and the rest;
    # rank 0 is taken to be the largest process (it holds the mesh and the matrix besides).
    # RSS comes in KiB, MUMPS reports MB of 10^6 bytes: both go to MiB here.
    rank0_extra_mb = max(rss2[0] / 1024 - m2max * MB, 0.0)
    scale = N / s1["dofs"]
    steps1, steps2 = s1["steps"], s2["steps"]
    f1 = s1["seconds"]["factorization"] / steps1
    f2 = s2["seconds"]["factorization"] / steps2
    eff = f1 / (2 * f2)
    rate = s1["mumps_factors"]["flops"] / f1
    other1 = (s1["wall_seconds"] - s1["seconds"]["factorization"]) / steps1
    print(f"measured at bunny:5k, k = 3: MUMPS total {m1} MB (np 1), {m2} MB (np 2, largest rank"
          f" {m2max} MB): growth {growth:.3f} per rank, imbalance {imbalance:.3f}; rank 0 extra"
          f" {rank0_extra_mb:.0f} MB; factorization {f1:.2f} s (np 1), {f2:.2f} s (np 2):"
          f" efficiency {eff:.2f}; {rate / 1e9:.2f} GFlop/s; other phases {other1:.2f} s/step")
    total_mb_1 = entries * mb_per_entry * MB  # MiB
    extra0 = rank0_extra_mb * scale
    print()
    print("| np | MUMPS memory per rank (GiB) | rank 0 in all (GiB) | factorization s/step | other s/step (rank 0) | s/step |")
    print("|---|---|---|---|---|---|")
    for p in nps:
        per_rank = total_mb_1 * (1 + growth * (p - 1)) / p * imbalance / 1024
        fact = flops / rate / (p * eff)
        other = other1 * scale
        print(f"| {p} | {per_rank:.1f} | {per_rank + extra0 / 1024:.1f} | {fact:.0f} | {other:.0f} | {fact + other:.0f} |")


if __name__ == "__main__":
    main()
