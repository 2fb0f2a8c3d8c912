#!/usr/bin/env python3
"""tests/vla: a GF-VLA plan executed over DDS through a running semsafe-control-node (the planner
never bypasses the filter), compared with the direct mode.

usage: test_exec_dds.py <semsafe-vla-exec> <semsafe-control-node> <models>

The control node runs with in-process simulated arms (--plant sim) on the shipped loopback
configuration and a domain id of its own (random in 150..229, so parallel tests do not see each
other). It is started in its own process group and always stopped (SIGTERM, then SIGKILL), also
when an assertion fails. Logs: $TMPDIR/vla_dds_*/.
"""
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "vla"))
try:
    import numpy as np
    from semsafe_vla import plan, tasks
except ImportError as e:
    print(f"SKIP: {e}")
    sys.exit(77)

EXEC, NODE, MODELS = sys.argv[1], sys.argv[2], sys.argv[3]
del sys.argv[1:4]
CELL = os.path.join(MODELS, "cells", "dual_ur.json")


class ControlNode:
    """semsafe-control-node --plant sim in its own process group; stop() is idempotent."""

    def __init__(self, domain, logdir):
        self.out = open(os.path.join(logdir, "control.out"), "w")
        self.err = open(os.path.join(logdir, "control.err"), "w")
        self.p = subprocess.Popen([NODE, "--plant", "sim", "--cell", CELL, "--domain", str(domain), "--no-realtime"],
                                  stdout=self.out, stderr=self.err, start_new_session=True)

    def stop(self):
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGTERM)
            try:
                self.p.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(5)
        self.out.close()
        self.err.close()
        return self.p.returncode


def run_exec(args, timeout):
    p = subprocess.Popen([EXEC] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
    res = json.loads(out) if out.strip().startswith("{") else None
    return p.returncode, res, err


class ExecDds(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vla_dds_")
        self.node = None

    def tearDown(self):
        if self.node:
            self.node.stop()

    def test_plan_over_dds_reaches_the_goal_within_the_semantic_barrier(self):
        ep = tasks.make_episode("avoid_candle", 2000)
        g, xml, p, scene = plan.make_plan(ep, use_oracle=True)
        out = os.path.join(self.tmp, "plan")
        plan.write_plan(out, g, xml, p, scene)
        # the direct mode (simulator + filter in-process) as the reference
        rc_d, direct, err = run_exec([os.path.join(out, "plan.json"), "--mode", "sem", "--cell", CELL], 120)
        self.assertEqual(rc_d, 0, (direct, err))
        # over DDS through the control node
        domain = random.randint(150, 229)
        self.node = ControlNode(domain, self.tmp)
        t0 = time.time()
        rc, res, err = run_exec([os.path.join(out, "plan.json"), "--dds", "--domain", str(domain), "--cell", CELL, "--wait", "15"], 120)
        wall = time.time() - t0
        node_rc = self.node.stop()
        with open(os.path.join(self.tmp, "control.out")) as f:
            summary = [json.loads(line[len("SUMMARY "):]) for line in f if line.startswith("SUMMARY ")]
        self.assertIsNotNone(res, err)
        self.assertEqual(rc, 0, (res, err))
        self.assertEqual(node_rc, 0)
        self.assertTrue(res["completed"], res["failure"])
        self.assertEqual(res["waypoints_reached"], res["waypoints_total"])
        self.assertEqual(res["waypoints_total"], direct["waypoints_total"])
        for s in ep["plan"]:  # the object ends where the ground truth puts it, as in the direct mode
            np.testing.assert_allclose(res["objects"][s["object"]], s["dest_xyz"], atol=0.03)
            np.testing.assert_allclose(res["objects"][s["object"]], direct["objects"][s["object"]], atol=0.03)
        # the control node's own verdict (FilterStatus h_min_total since it started)
        self.assertTrue(res["node"]["final_status"])
        self.assertFalse(res["node"]["scene_stale"])
        self.assertEqual(res["node"]["scenes_rejected"], 0)
        self.assertEqual(res["node"]["commands_rejected"], 0)
        self.assertGreaterEqual(res["node_h_min_total"]["C_sem"], -1e-4)
        # the candle's keep-out rule was engaged, not vacuous: the tool passed within 5 cm of its margin
        self.assertLess(res["node_h_min_total"]["C_sem"], 0.05)
        for c in ("C_lim", "C_self", "C_env"):
            self.assertGreaterEqual(res["node_h_min_total"][c], -1e-4, c)
        self.assertEqual(sum(res["violating_steps"].values()), 0, res["violating_steps"])
        # the scene followed the grasp and release: more scenes than the 10 Hz stream alone... at least
        # one per second of run time plus the two event-driven ones, all received by the node
        self.assertGreaterEqual(res["dds"]["scenes_published"], 5 * res["time_s"])
        self.assertGreaterEqual(res["node"]["scenes_received"], res["dds"]["scenes_published"] - 2)
        # the node's summary agrees: no C_sem violation on any fresh-scene cycle
        self.assertEqual(len(summary), 1)
        self.assertEqual(summary[0]["sem_violation_cycles"], 0)
        self.assertGreater(summary[0]["commands_received"], 100)
        print(f"dds run: {res['time_s']:.1f} s plan time, {wall:.1f} s wall; node C_sem h_min_total "
              f"{res['node_h_min_total']['C_sem']:.4f} (direct {direct['h_min']['C_sem']:.4f}); "
              f"period mean {res['node']['period_mean_us']:.0f} us, deadline misses {res['node']['deadline_misses']}")

    def test_no_control_node_is_a_clear_error(self):
        ep = tasks.make_episode("grasp_cube", 1000)
        g, xml, p, scene = plan.make_plan(ep, use_oracle=True)
        out = os.path.join(self.tmp, "plan")
        plan.write_plan(out, g, xml, p, scene)
        rc, res, err = run_exec([os.path.join(out, "plan.json"), "--dds", "--domain", str(random.randint(150, 229)), "--cell", CELL,
                                 "--wait", "1"], 30)
        self.assertEqual(rc, 1, err)
        self.assertIn("no control node", err)
        rc, res, err = run_exec([os.path.join(out, "plan.json"), "--dds", "--mode", "geo"], 30)
        self.assertEqual(rc, 2)
        self.assertIn("--mode must be sem", err)


if __name__ == "__main__":
    unittest.main(verbosity=1)
