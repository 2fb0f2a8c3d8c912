#!/usr/bin/env python3
"""The soak's worst-episode images (usage: test_soak_images.py <semsafe-soak> <out dir>).

One liquid_over episode at the torque level with traces (every replay is exact); both renderers run over
its directory and write a PNG per worst episode; the geometry file's worst value is the smallest
clearance the soak's report gives, and the per-step trace has it at the geometry's worst step (the
three are written by different code paths, the report from the first run)."""
import csv
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
soak, out = sys.argv[1], sys.argv[2]
r = subprocess.run([soak, "--family", "liquid_over", "--seed", "5", "--episodes", "1", "--level", "torque", "--jobs", "1", "--out", out],
                   capture_output=True, text=True, timeout=600)
assert r.returncode == 0, r.stderr
assert " 0 silent" in r.stdout, r.stdout
geo = os.path.join(out, "worst_liquid_over_torque_geometry.json")
doc = json.load(open(geo))
assert doc["frames"] and len(doc["frames"]) == 200, len(doc["frames"])  # 2000 steps, every 10th
assert len(doc["frames"][0]["capsules"]) >= 12 and len(doc["frames"][0]["held"]) == 2, doc["frames"][0].keys()  # both arms hold something
report = json.load(open(os.path.join(out, "soak.json")))
ep = report["episode_results"][0]
smallest = min(ep["judge"]["min_value"][c] for c in ("C_self", "C_env", "C_sem"))
assert abs(doc["worst"]["value"] - smallest) < 1e-12, (doc["worst"], ep["judge"])
cat = doc["worst"]["constraint"].split(" ")[0]
with open(os.path.join(out, "worst_liquid_over_torque.csv")) as f:
    f.readline()
    rows = list(csv.DictReader(f))
k = doc["worst"]["step"]
assert abs(float(rows[k]["judge_" + cat]) - doc["worst"]["value"]) < 1e-5, (rows[k], doc["worst"])
for script in ("plot_soak_episode.py", "plot_soak_trace.py"):
    r = subprocess.run([sys.executable, os.path.join(ROOT, "conformance", script), out], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, (script, r.stdout, r.stderr)
for png in ("worst_liquid_over_torque_geometry.png", "worst_liquid_over_torque.png"):
    p = os.path.join(out, png)
    assert os.path.exists(p) and os.path.getsize(p) > 20000, p
print(f"soak images: worst {doc['worst']['constraint']} {doc['worst']['value']:+.4f} at step {k}; PNGs in {out}")
