#!/usr/bin/env python3
"""Plots a semsafe-soak worst-episode trace (run with /usr/bin/python3; needs matplotlib + numpy).

usage: plot_soak_trace.py TRACE.csv [OUT.png]
       plot_soak_trace.py SOAK_DIR            (every worst_*.csv in it, PNG beside each)

TRACE.csv is written by semsafe-soak (DIR/worst_<family>_<level>.csv): one row per step with the
filter's outcome, the filter's own h_min per category and the judge's minimum per category. One
panel per category (C_self, C_env, C_sem; C_lim when it comes close): the judge's value (solid)
against the filter's (dashed), h = 0 marked, and the steps the filter flagged shaded (slack
orange, fallback red, rejected input grey); violating steps are dotted orange when the filter saw
them (its own h < 0, or slack/fallback) and crossed red when silent. Exit status 2 when matplotlib or numpy is missing (a plot was asked for).
"""
import csv
import glob
import os
import sys

CATS = ["C_lim", "C_self", "C_env", "C_sem"]
SHADE = {"slack": "#f5a623", "fallback": "#d0021b", "invalid": "#9b9b9b"}
VIOLATION_TOLERANCE = 1e-4  # a constraint below -1e-4 (m, rad, rad/s, N·m) is violated, as in the soak


def read_trace(path):
    with open(path) as f:
        first = f.readline()
        name = first[2:].strip() if first.startswith("#") else os.path.basename(path)
        if not first.startswith("#"):
            f.seek(0)
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no steps")
    for key in ("t_s", "outcome", "judge_C_env", "filter_C_env"):
        if key not in rows[0]:
            raise ValueError(f"{path}: not a semsafe-soak trace (no column {key})")
    return name, rows


def _col(rows, key):
    import numpy as np
    return np.array([float(r[key]) if r[key] not in ("", None) else np.nan for r in rows])


def _bands(t, outcome, which):
    """[(t0, t1)] of consecutive steps whose outcome is `which`."""
    out, start = [], None
    for i, o in enumerate(outcome):
        if o == which and start is None:
            start = i
        if o != which and start is not None:
            out.append((t[start], t[i]))
            start = None
    if start is not None:
        out.append((t[start], t[-1]))
    return out


def plot(path, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    name, rows = read_trace(path)
    t = _col(rows, "t_s")
    outcome = [r["outcome"] for r in rows]
    cats = [c for c in CATS if c != "C_lim" or np.nanmin(_col(rows, "judge_" + c)) < 0.05]
    fig, axes = plt.subplots(len(cats), 1, figsize=(10, 2.4 * len(cats)), sharex=True, squeeze=False)
    for ax, c in zip(axes[:, 0], cats):
        j, fl = _col(rows, "judge_" + c), _col(rows, "filter_" + c)
        for which, colour in SHADE.items():
            for a, b in _bands(t, outcome, which):
                ax.axvspan(a, b, color=colour, alpha=0.25, lw=0)
        ax.plot(t, j, color="#1f3a93", lw=1.4, label="judge (executed trajectory)")
        ax.plot(t, fl, color="#2ca02c", lw=1.0, ls="--", label="filter's own h_min")
        ax.axhline(0.0, color="k", lw=0.8)
        # the judge's violation threshold; silent: the filter reported h >= 0 without slack/fallback
        violating = j < -VIOLATION_TOLERANCE
        unflagged = np.array([o in ("nominal", "modified") for o in outcome])
        silent = violating & unflagged & ~(fl < 0)
        seen = violating & ~silent
        if seen.any():
            ax.plot(t[seen], j[seen], ".", color="#f5a623", ms=3, label="violation the filter saw")
        if silent.any():
            ax.plot(t[silent], j[silent], "x", color="#d0021b", ms=5, label="silent violation")
        if seen.any() or silent.any():
            ax.legend(loc="lower left", fontsize=8)
        finite = np.concatenate([j[np.isfinite(j)], fl[np.isfinite(fl)]])
        if finite.size:
            lo, hi = float(np.min(finite)), float(np.percentile(finite, 95))
            pad = 0.1 * max(hi - lo, 1e-3)
            ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(c + " h")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(f"{name}: judge vs filter (shaded: slack / fallback / rejected)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    worst = min((float(r["worst_value"]), r["worst_constraint"]) for r in rows if r["worst_value"] not in ("", None))
    print(f"{png}: {name}, {len(rows)} steps, tightest {worst[1]} = {worst[0]:.4g}")


def main(argv):
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__)
        return 0 if len(argv) >= 2 else 2
    try:
        import matplotlib  # noqa: F401
        import numpy  # noqa: F401
    except ImportError as e:
        print(f"plot_soak_trace.py: {e} (apt-get install python3-matplotlib python3-numpy)", file=sys.stderr)
        return 2
    target = argv[1]
    if os.path.isdir(target):
        traces = sorted(glob.glob(os.path.join(target, "worst_*.csv")))
        if not traces:
            print(f"plot_soak_trace.py: no worst_*.csv in {target}", file=sys.stderr)
            return 2
        jobs = [(p, p[:-4] + ".png") for p in traces]
    else:
        jobs = [(target, argv[2] if len(argv) > 2 else target.rsplit(".", 1)[0] + ".png")]
    for p, png in jobs:
        try:
            plot(p, png)
        except (OSError, ValueError, KeyError) as e:
            print(f"plot_soak_trace.py: {e}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
