#!/usr/bin/env python3
"""Soak episodes reproduce exactly (usage: test_soak_reproducible.py <semsafe-soak> <out dir>).

The stale_scene and moving_object families depend on the scene's age (when it goes stale; how far
a moving object is extrapolated). Their stamps and ages run on each episode's simulated clock, so
that a run on one job and a run on two jobs (other timing, other load) send the same commands: the
per-episode command digests (FNV-1a over every command) and judge figures must match exactly."""
import json
import os
import subprocess
import sys

soak, out = sys.argv[1], sys.argv[2]


def run(family, level, jobs):
    d = os.path.join(out, f"{family}_{level}_j{jobs}")
    r = subprocess.run([soak, "--family", family, "--seed", "4252", "--episodes", "4", "--level", level, "--jobs", str(jobs),
                        "--no-traces", "--out", d], capture_output=True, text=True, timeout=600)
    assert r.returncode in (0, 3), r.stderr
    doc = json.load(open(os.path.join(d, "soak.json")))
    return {e["seed"]: e for e in doc["episode_results"]}


for family, level in (("stale_scene", "velocity"), ("stale_scene", "torque"), ("moving_object", "torque")):
    a, b = run(family, level, 1), run(family, level, 2)
    assert sorted(a) == sorted(b) and len(a) == 4, (sorted(a), sorted(b))
    for seed in a:
        ea, eb = a[seed], b[seed]
        assert len(ea["command_digest"]) == 16, ea
        assert ea["command_digest"] == eb["command_digest"], (family, level, seed, ea["command_digest"], eb["command_digest"])
        assert ea["judge"] == eb["judge"], (family, level, seed)
        assert ea["outcomes"] == eb["outcomes"], (family, level, seed)
        if family == "stale_scene":
            assert ea["outcomes"]["stale"] > 0, ea  # the scene did go stale
    print(f"{family} {level}: 4 episodes, digests equal on 1 and 2 jobs")
print("ok")
