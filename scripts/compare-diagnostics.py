#!/usr/bin/env python3
"""Compares the diagnostics.csv files of two run directories column by column.

    python3 scripts/compare-diagnostics.py A B [--rel 1e-9] [--floor 1e-5] [--exact]

Every column but wall_s and t_* (timings) must agree to --rel relative, measured as
|a - b| / max(|a|, |b|, s): s is the natural scale of a column whose value is a
cancellation of O(s) terms (the momentum against max_u*area, l_z against max_u*area*R,
omega against max_u/R, R the radius of the sphere of the same area), else the absolute
floor (default 1e-5), for the other columns that sit near zero at round-off (phi,
d_volume); --exact demands bit-identical values. A and B may be run directories or
parent directories holding several runs with the same names. Exit 1 on any difference.
"""
import csv, math, os, sys


def read(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def compare(a, b, rel, floor, exact):
    ha, ra = read(a)
    hb, rb = read(b)
    if ha != hb:
        return [f"headers differ: {ha} vs {hb}"]
    if len(ra) != len(rb):
        return [f"{len(ra)} rows vs {len(rb)}"]
    bad = []
    worst = (0.0, "")

    def column(name):
        j = ha.index(name)
        return [float(r[j]) for r in ra]

    max_u, area = (column("max_u"), column("area")) if "max_u" in ha else (None, None)

    def scale(name, i):
        if max_u is None:
            return floor
        r = math.sqrt(area[i] / (4 * math.pi))
        if name in ("momentum_x", "momentum_y", "momentum_z"):
            return max_u[i] * area[i]
        if name == "l_z":
            return max_u[i] * area[i] * r
        if name == "omega":
            return max_u[i] / r
        return floor

    for j, name in enumerate(ha):
        if name == "wall_s" or name.startswith("t_") or name.endswith("_s"):
            continue
        col_a = [r[j] for r in ra]
        col_b = [r[j] for r in rb]
        if exact:
            for i, (x, y) in enumerate(zip(col_a, col_b)):
                if x != y:
                    bad.append(f"{name} row {i}: {x} vs {y}")
            continue
        try:
            fa = [float(x) for x in col_a]
            fb = [float(y) for y in col_b]
        except ValueError:
            for i, (x, y) in enumerate(zip(col_a, col_b)):
                if x != y:
                    bad.append(f"{name} row {i}: {x!r} vs {y!r}")
            continue
        for i, (x, y) in enumerate(zip(fa, fb)):
            if x == y or (math.isnan(x) and math.isnan(y)):
                continue
            d = abs(x - y) / max(abs(x), abs(y), scale(name, i), 1e-300)
            if d > worst[0]:
                worst = (d, f"{name} row {i}")
            if d > rel:
                bad.append(f"{name} row {i}: {x!r} vs {y!r} (rel {d:.2e})")
    if not exact:
        print(f"  largest relative difference {worst[0]:.2e} ({worst[1] or '-'})")
    return bad


def main():
    args = sys.argv[1:]
    rel, floor, exact = 1e-9, 1e-5, False
    pos = []
    i = 0
    while i < len(args):
        if args[i] == "--rel":
            rel = float(args[i + 1]); i += 2
        elif args[i] == "--floor":
            floor = float(args[i + 1]); i += 2
        elif args[i] == "--exact":
            exact = True; i += 1
        else:
            pos.append(args[i]); i += 1
    a, b = pos
    pairs = []
    if os.path.exists(os.path.join(a, "diagnostics.csv")):
        pairs.append((a, b))
    else:
        for name in sorted(os.listdir(a)):
            if os.path.exists(os.path.join(a, name, "diagnostics.csv")):
                pairs.append((os.path.join(a, name), os.path.join(b, name)))
    failed = False
    for x, y in pairs:
        print(f"{x} vs {y}:")
        bad = compare(os.path.join(x, "diagnostics.csv"), os.path.join(y, "diagnostics.csv"), rel, floor, exact)
        if bad:
            failed = True
            for line in bad[:20]:
                print("  DIFF", line)
            print(f"  {len(bad)} differences")
        else:
            print("  identical" if exact else f"  equal to {rel:g}")
    sys.exit(1 if failed or not pairs else 0)


main()
