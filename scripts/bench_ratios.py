#!/usr/bin/env python3
"""Summarise a semsafe_bench_dynamics JSON: semsafe vs KDL per algorithm and arm.

usage: bench_ratios.py dynamics.json [--min-ratio 3]
Uses the median aggregate when repetitions were run, otherwise the single result. Exits 1 when a
ratio is below --min-ratio (default: report only)."""
import json
import sys

path = sys.argv[1]
min_ratio = float(sys.argv[sys.argv.index("--min-ratio") + 1]) if "--min-ratio" in sys.argv else None
bench = json.load(open(path))["benchmarks"]
times = {}
for b in bench:
    name = b.get("run_name", b["name"])
    if b.get("aggregate_name", "median") != "median":
        continue
    times[name] = b["real_time"] if b.get("time_unit", "ns") == "ns" else b["real_time"] * 1000.0
worst = None
print(f"{'algorithm':<24}{'semsafe [ns]':>14}{'KDL [ns]':>12}{'KDL/semsafe':>13}")
for name in sorted(times):
    if not name.startswith("dynamics/"):
        continue
    kdl = "kdl/" + name[len("dynamics/"):]
    if kdl in times:
        r = times[kdl] / times[name]
        worst = r if worst is None else min(worst, r)
        print(f"{name[9:]:<24}{times[name]:>14.1f}{times[kdl]:>12.1f}{r:>12.2f}x")
    else:
        print(f"{name[9:]:<24}{times[name]:>14.1f}{'—':>12}{'':>13}")
if min_ratio is not None and worst is not None and worst < min_ratio:
    print(f"worst ratio {worst:.2f}x < {min_ratio}x")
    sys.exit(1)
