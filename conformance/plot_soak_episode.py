#!/usr/bin/env python3
"""Renders a semsafe-soak worst episode (run with /usr/bin/python3; needs matplotlib + numpy).

usage: plot_soak_episode.py GEOMETRY.json [OUT.png]
       plot_soak_episode.py SOAK_DIR          (every worst_*_geometry.json in it, PNG beside each)

GEOMETRY.json is written by semsafe-soak (DIR/worst_<family>_<level>_geometry.json): the scene's
free objects (world vertices), then every 10 steps both arms' collision capsules, the TCPs, the
held objects (and, in a moving scene, the free objects where they are), and the judge's worst
constraint with its step. The image: a top view (x, y) and a side view (x, z) at three moments —
half a second before the judge's worst step, at it, and half a second after — with the objects'
hulls, the capsules (UR5e blue, UR10e orange), the held objects (green) and the TCP paths so far.
Exit status 2 when matplotlib or numpy is missing (an image was asked for), 1 on a bad file.
"""
import glob
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plot_certificate import _hull2d as hull2d  # noqa: E402  (the 2-D hull the episode images share)

COLORS = {0: "tab:blue", 1: "tab:orange"}


def load(path):
    with open(path) as f:
        doc = json.load(f)
    for key in ("name", "objects", "frames", "worst"):
        if key not in doc:
            raise ValueError(f"{path}: not a semsafe-soak geometry file (no '{key}')")
    if not doc["frames"]:
        raise ValueError(f"{path}: no frames")
    return doc


def render(path, out=None):
    import numpy as np
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon
    doc = load(path)
    frames = doc["frames"]
    times = np.array([f["t_s"] for f in frames])
    w = doc["worst"]
    t_worst = w["t_s"] if w.get("step", -1) >= 0 else times[-1]
    picks = []
    for t in (t_worst - 0.5, t_worst, t_worst + 0.5):
        k = int(np.argmin(np.abs(times - t)))
        if k not in picks:
            picks.append(k)
    fig, axes = plt.subplots(len(picks), 2, figsize=(11, 4.2 * len(picks)), squeeze=False)
    words = doc["name"].split("_")
    for row, k in enumerate(picks):
        fr = frames[k]
        objects = dict(doc["objects"])
        objects.update(fr.get("objects", {}))  # a moving scene: where the objects are now
        for col, (i, j, view) in enumerate([(0, 1, "top view (x, y)"), (0, 2, "side view (x, z)")]):
            ax = axes[row][col]
            for oid, verts in objects.items():
                v = np.array(verts)
                ax.add_patch(Polygon(np.array(hull2d(v[:, [i, j]])), closed=True, fc="0.6", alpha=0.55, ec="k", lw=0.6))
                if col == 0:
                    ax.text(v[:, 0].mean(), v[:, 1].mean(), oid, fontsize=6, ha="center")
            for h in fr["held"]:
                v = np.array(h["vertices"])
                ax.add_patch(Polygon(np.array(hull2d(v[:, [i, j]])), closed=True, fc="tab:green", alpha=0.6, ec="k", lw=0.6))
            for cap in fr["capsules"]:
                arm, a, b, r = int(cap[0]), np.array(cap[1:4]), np.array(cap[4:7]), cap[7]
                ax.plot([a[i], b[i]], [a[j], b[j]], color=COLORS.get(arm, "k"), lw=max(1.0, r * 110), alpha=0.5, solid_capstyle="round")
            for arm in (0, 1):
                path_xyz = np.array([f["tcp"][arm] for f in frames[: k + 1]])
                ax.plot(path_xyz[:, i], path_xyz[:, j], color=COLORS[arm], lw=0.8)
            if col == 1:
                ax.axhline(0.0, color="k", lw=1)
            ax.set_xlim(-0.4, 1.6)
            ax.set_ylim((-0.9, 0.9) if col == 0 else (-0.1, 1.3))
            ax.set_aspect("equal")
            mark = " ← worst" if abs(fr["t_s"] - t_worst) < 0.011 else ""
            ax.set_title(f"t = {fr['t_s']:.2f} s — {view}{mark}", fontsize=8)
    fig.suptitle(f"{doc['name']} ({' '.join(words[:-1])}): judge's worst {w['constraint']} = {w['value']:+.4f} "
                 f"at t = {t_worst:.2f} s", fontsize=9)
    fig.tight_layout()
    out = out or path[: -len(".json")] + ".png"
    fig.savefig(out, dpi=80)
    plt.close(fig)
    print(f"{path} -> {out}")
    return out


def main(argv):
    if len(argv) not in (2, 3):
        print(__doc__)
        return 2
    try:
        import matplotlib  # noqa: F401
        import numpy  # noqa: F401
    except ImportError as e:
        print(f"plot_soak_episode: {e} (run with /usr/bin/python3 and python3-matplotlib, python3-numpy)")
        return 2
    try:
        if os.path.isdir(argv[1]):
            files = sorted(glob.glob(os.path.join(argv[1], "worst_*_geometry.json")))
            if not files:
                print(f"plot_soak_episode: no worst_*_geometry.json in {argv[1]}")
                return 1
            for f in files:
                render(f)
        else:
            render(argv[1], argv[2] if len(argv) == 3 else None)
    except (OSError, ValueError, KeyError, IndexError) as e:
        print(f"plot_soak_episode: {e}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
