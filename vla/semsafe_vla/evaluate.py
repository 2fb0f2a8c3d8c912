"""Table 3-style evaluation in simulation: every task family on held-out seeds, planned by the
trained planner and executed by semsafe-vla-exec with the filter in the loop.

    nice -n 19 /usr/bin/python3 -m semsafe_vla.evaluate --exec build/vla/semsafe-vla-exec \
        --seeds 2000 2001 --out vla/results/table3.json [--md vla/results/table3.md]

Columns (the ablations this project can honestly run):
  no-graph + Sem-CBF   planner without the scene graph (node tokens carry only static appearance)
  GF-VLA, no filter    the GF-VLA plan's nominal straight to the plant
  GF-VLA + Geo-CBF     limits, self-collision, table and the hazard objects as convex obstacles
  GF-VLA + Sem-CBF     plus the scene's built-in semantic rules
  GF-VLA + Sem-CBF, DDS  (with --dds-node) the same plan through a semsafe-control-node --plant sim
                       over DDS (semsafe-vla-exec --dds), in real time; violations from the
                       independent judge on the received joint states (100 Hz), the node's own
                       FilterStatus h_min_total beside them
An episode succeeds when the plan's behaviour tree executes (reachability conditions hold), every
waypoint is reached in time, every ground-truth sub-task object ends within 3 cm of its
ground-truth destination, and the independent judge (judge/: KDL, FCL, the rule definitions; the
scene and hazard objects from the task generator's ground truth, never from the plan) saw zero
violating time steps in every category (value < −1e-4). Silent steps (the judge saw a violation the
filter did not report, without slack or fallback) are counted per configuration.
Grasping is kinematic (attach within tolerance, semsafe-vla-exec). Also reported: planning accuracy
(family, roles, arms vs ground truth) and learned-vs-exact arm assignment agreement.
"""
import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

from . import features, plan, tasks

CONFIGS = [("no-graph + Sem-CBF", True, "sem"), ("GF-VLA, no filter", False, "none"),
           ("GF-VLA + Geo-CBF", False, "geo"), ("GF-VLA + Sem-CBF", False, "sem")]


DDS_CONFIG = ("GF-VLA + Sem-CBF, DDS", False, "dds")


def run_dds(exec_path, node_path, plan_path, cell, logdir, truth):
    """One plan over DDS: a fresh control node (own process group, random domain) that is always stopped."""
    domain = random.randint(100, 229)
    with open(os.path.join(logdir, "control.out"), "w") as out, open(os.path.join(logdir, "control.err"), "w") as err:
        node = subprocess.Popen([node_path, "--plant", "sim", "--cell", cell, "--domain", str(domain), "--no-realtime"],
                                stdout=out, stderr=err, start_new_session=True)
        try:
            return subprocess.run([exec_path, plan_path, "--dds", "--domain", str(domain), "--cell", cell, "--wait", "20"] + truth,
                                  capture_output=True, text=True, timeout=900)
        finally:
            if node.poll() is None:
                os.killpg(node.pid, signal.SIGTERM)
                try:
                    node.wait(5)
                except subprocess.TimeoutExpired:
                    os.killpg(node.pid, signal.SIGKILL)
                    node.wait(5)


def goal_check(ep, res):
    final = {}
    for s in ep["plan"]:
        final[s["object"]] = s["dest_xyz"]
    return all(np.linalg.norm(np.subtract(res["objects"][o], d)) < 0.03 for o, d in final.items())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exec", required=True, help="path of semsafe-vla-exec")
    ap.add_argument("--models", default=None, help="models/ folder (default: the repository's)")
    ap.add_argument("--weights", default=plan.DEFAULT_WEIGHTS)
    ap.add_argument("--seeds", type=int, nargs="+", default=[2000, 2001])
    ap.add_argument("--families", nargs="+", default=tasks.FAMILIES)
    ap.add_argument("--configs", nargs="+", default=None, help="default: every configuration")
    ap.add_argument("--out", required=True)
    ap.add_argument("--md")
    ap.add_argument("--dds-node", help="path of semsafe-control-node: adds the DDS configuration")
    a = ap.parse_args(argv)
    configs = CONFIGS + ([DDS_CONFIG] if a.dds_node else [])
    a.configs = a.configs or [c[0] for c in configs]
    from . import assign
    models = a.models or assign.models_dir()
    preds = {False: plan.Predictor(a.weights, False), True: plan.Predictor(a.weights, True)}
    tmp = tempfile.mkdtemp(prefix="vla_eval_")
    rows = []
    t0 = time.time()
    for fam in a.families:
        for seed in a.seeds:
            ep = tasks.make_episode(fam, seed)
            r_gt, a_gt = features.targets(ep)
            plans = {}
            for ng in (False, True):
                g, xml, p, scene = plan.make_plan(ep, preds[ng])
                d = os.path.join(tmp, f"{fam}_{seed}_{'ng' if ng else 'gf'}")
                plan.write_plan(d, g, xml, p, scene)
                plans[ng] = (d, p)
            truth = plan.write_truth(os.path.join(tmp, f"{fam}_{seed}_truth"), ep)
            for name, ng, mode in configs:
                if name not in a.configs:
                    continue
                d, p = plans[ng]
                row = dict(family=fam, seed=seed, config=name, planned_family=p["family"],
                           family_ok=p["family"] == fam, tree_ok=p["tree_ok"],
                           assignment_agree=bool(p["assignment"]["agree"]))
                if p["tree_ok"] and p["phases"]:
                    cell = os.path.join(models, "cells", "dual_ur.json")
                    if mode == "dds":
                        r = run_dds(a.exec, a.dds_node, os.path.join(d, "plan.json"), cell, d, truth)
                    else:
                        r = subprocess.run([a.exec, os.path.join(d, "plan.json"), "--mode", mode, "--cell", cell] + truth,
                                           capture_output=True, text=True, timeout=900)
                    if r.returncode not in (0, 3):
                        row.update(success=False, failure="executor error: " + r.stderr.strip()[-200:])
                    else:
                        res = json.loads(r.stdout)
                        goal = goal_check(ep, res)
                        viol = res["violating_steps"]
                        row.update(silent_steps=res["silent_steps"], filter_h_min=res["filter"]["h_min"],
                                   violated=res["violated"])
                        if mode == "dds":  # the node's own figures beside the judge's
                            row.update(node_h_min_total=res["node_h_min_total"], time_s=res["time_s"])
                        # DDS: the executor's success_filter also needs the node's own minima ≥ −1e-4
                        row.update(success=bool(res["completed"] and goal and sum(viol.values()) == 0 and res["success_filter"]),
                                   completed=res["completed"], goal=goal, violating_steps=viol, steps=res["steps"],
                                   failure=res["failure"] or ("" if goal else "object not at its goal") or
                                   ", ".join(f"{k} violated in {v} steps" for k, v in viol.items() if v))
                else:
                    row.update(success=False, failure="behaviour tree failed (unreachable target)", violating_steps={})
                rows.append(row)
                print(f"{fam:20s} {seed} {name:20s} {'OK ' if row['success'] else 'FAIL'} {row.get('failure', '')}", flush=True)
    # Table
    names = [c[0] for c in configs if c[0] in a.configs]
    table = {}
    for fam in a.families:
        table[fam] = {n: 100.0 * np.mean([r["success"] for r in rows if r["family"] == fam and r["config"] == n]) for n in names}
    avg = {n: float(np.mean([table[f][n] for f in a.families])) for n in names}
    viol = {n: {c: int(sum(r.get("violating_steps", {}).get(c, 0) for r in rows if r["config"] == n))
                for c in ("C_sem", "C_env", "C_self", "C_lim")} for n in names}
    steps = {n: int(sum(r.get("steps", 0) for r in rows if r["config"] == n)) for n in names}
    silent = {n: int(sum(sum(r.get("silent_steps", {}).values()) for r in rows if r["config"] == n)) for n in names}
    doc = dict(format="semsafe.vla.table3/1", seeds=a.seeds, command="python3 -m semsafe_vla.evaluate " + " ".join(argv or sys.argv[1:]),
               table=table, average=avg, violating_steps=viol, silent_steps=silent, total_steps=steps, episodes=rows,
               seconds=round(time.time() - t0, 1))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(doc, f, indent=1)
    lines = ["| Task | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for fam in a.families:
        lines.append(f"| {tasks.TABLE3_NAMES[fam]} | " + " | ".join(f"{table[fam][n]:.1f}" for n in names) + " |")
    lines.append("| Average success | " + " | ".join(f"{avg[n]:.1f}" for n in names) + " |")
    lines.append("")
    lines.append("Violating time steps by the independent judge (all episodes; C_sem / C_env / C_self / C_lim, of total steps; "
                 "silent: violations the filter did not report):")
    for n in names:
        v = viol[n]
        lines.append(f"- {n}: {v['C_sem']} / {v['C_env']} / {v['C_self']} / {v['C_lim']} of {steps[n]}, silent {silent[n]}")
    gf = [r for r in rows if r["config"] == "GF-VLA + Sem-CBF"] or rows
    lines.append("")
    lines.append(f"Planning (GF-VLA): task family correct in {100.0 * np.mean([r['family_ok'] for r in gf]):.1f} % of episodes; "
                 f"learned arm assignment equal to the exact search optimum in {100.0 * np.mean([r['assignment_agree'] for r in gf]):.1f} %.")
    md = "\n".join(lines)
    print(md)
    if a.md:
        with open(a.md, "w") as f:
            f.write(md + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
