#!/usr/bin/env python3
"""python_filter.py — the semsafe Python binding in a closed loop.

The dual-arm cell, a torque-level filter with a laptop-sized box on the table, the semsafe
simulator as the plant; the nominal sends the UR5e's TCP into the box and the UR10e's TCP to
where the UR5e's TCP is. The semantic scene of paper Table 4 {laptop, electronics}
(models/scenes/table4_electronics.json: the UR5e holds a filled cup, the UR10e a wet funnel) is
attached, so the built-in rules keep the liquids from above the laptop and the phone (--no-scene
runs without it). Prints min h per category and the constraints that were active.

    SEMSAFE_LIBRARY=build/libsemsafe.so SEMSAFE_MODELS_DIR=models python3 examples/python_filter.py [--steps N]
"""
import argparse
import collections
import math
import sys

try:
    import numpy as np
    import semsafe
except ImportError as e:  # ctest: exit 77 = skipped
    print(f"SKIP: {e}")
    sys.exit(77)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1500, help="control steps at 500 Hz")
    ap.add_argument("--level", choices=["torque", "velocity"], default="torque")
    ap.add_argument("--no-scene", action="store_true", help="geometric rules only (C_sem off)")
    args = ap.parse_args()
    with open(semsafe.models_dir() + "/scenes/table4_electronics.json") as fh:
        scene_json = fh.read()

    box = np.array([[x, y, z] for x in (0.4, 0.7) for y in (0.25, 0.45) for z in (0.0, 0.03)])
    home = np.array([0.0, -1.6, 1.6, -1.6, -1.6, 0.0] * 2)
    with semsafe.Cell.load(semsafe.models_dir() + "/cells/dual_ur.json") as cell, \
            semsafe.Filter(cell, args.level, obstacles={"laptop": box}) as f, \
            semsafe.Simulator(cell, actuation=args.level, hard_stops=False, velocity_bandwidth_rad_s=1000.0) as sim, \
            semsafe.Scene(cell, max_age_s=2.0) as scene:
        # Staleness is judged on the wall clock and this simulation need not run in real time, so the
        # scene may be 2 s old (default 0.5 s); the loop republishes it every 100 steps (5 Hz of
        # simulated time), as a perception thread would.
        if not args.no_scene:
            scene.set_json(scene_json)
            f.attach_scene(scene)
            print(f"scene: {len(scene.rule_names())} active rules, e.g. " + ", ".join(scene.rule_names()[:3]))
        sim.set_state(home)
        p0, R0 = sim.tcp_pose(0)
        p1, R1 = sim.tcp_pose(1)
        targets = [(box.mean(axis=0), R0), (p0, R1)]
        min_h = {c: math.inf for c in semsafe.CATEGORIES}
        active = collections.Counter()
        u = np.empty(cell.dof)
        worst = 0.0
        stale = 0
        for k in range(args.steps):
            if not args.no_scene and k > 0 and k % 100 == 0:
                scene.set_json(scene_json)
            q, qd = sim.state()
            f.step(q, qd, targets=targets, out=u)
            d = f.diagnostics()
            for c, h in d["h_min"].items():
                min_h[c] = min(min_h[c], h)
            active.update(n.split(" ")[0] + " " + n.split(" ", 1)[1].split(" ")[0] for n in d["active_row_names"])
            worst = max(worst, d["compute_time_s"])
            stale += d["scene_stale"]
            sim.set_command(u)
            sim.step()
        print(f"semsafe {semsafe.__version__} ({semsafe.library_path}), {args.level} level, {args.steps} steps")
        print("min h: " + ", ".join(f"{c} {h:.4f}" for c, h in min_h.items() if math.isfinite(h)))
        print("most active constraints:", ", ".join(f"{n} ({k})" for n, k in active.most_common(4)))
        print(f"worst step compute time {1e6 * worst:.0f} us (inside the filter)")
        ok = all(min_h[c] >= -1e-4 for c in ("C_lim", "C_self", "C_env") + (() if args.no_scene else ("C_sem",))) and stale == 0
        print("barriers kept" if ok else "BARRIER VIOLATED")
        return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
