#!/usr/bin/env python3
"""tests/vla: plans executed by semsafe-vla-exec with the filter in the loop (usage: test_exec.py <exec> <models>)."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "vla"))
try:
    import numpy as np
    from semsafe_vla import plan, tasks
except ImportError as e:
    print(f"SKIP: {e}")
    sys.exit(77)

EXEC, MODELS = sys.argv[1], sys.argv[2]
del sys.argv[1:3]


def run(ep, mode, tmp, edit=None, edit_scene=None):
    """Plans `ep` (oracle), optionally edits the plan / the plan's scene, and executes it; the judge
    judges against the generator's ground truth."""
    g, xml, p, scene = plan.make_plan(ep, use_oracle=True)
    if edit:
        edit(p)
    if edit_scene:
        edit_scene(scene)
    out = os.path.join(tmp, f"{ep['family']}_{mode}")
    plan.write_plan(out, g, xml, p, scene)
    truth = plan.write_truth(out, ep)
    r = subprocess.run([EXEC, os.path.join(out, "plan.json"), "--mode", mode, "--cell", MODELS + "/cells/dual_ur.json"] + truth,
                       capture_output=True, text=True, timeout=600)
    return r.returncode, (json.loads(r.stdout) if r.stdout.strip().startswith("{") else None), r.stderr


class Exec(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vla_exec_")

    def test_pick_place_reaches_the_goal_without_violations(self):
        ep = tasks.make_episode("grasp_cube", 1000)
        rc, res, err = run(ep, "sem", self.tmp)
        self.assertEqual(rc, 0, (res, err))
        self.assertTrue(res["success_filter"])
        self.assertEqual(res["waypoints_reached"], res["waypoints_total"])
        for s in ep["plan"]:  # the object ends where the ground truth puts it
            np.testing.assert_allclose(res["objects"][s["object"]], s["dest_xyz"], atol=0.03)
        self.assertEqual(sum(res["violating_steps"].values()), 0)

    def test_hazard_plan_violates_without_filter_not_with_sem_cbf(self):
        ep = tasks.make_episode("avoid_candle", 1000)

        def straight(p):  # the nominal without the planner's detour: straight over the candle
            for ph in p["phases"]:
                for wl in ph["arms"].values():
                    wl[:] = [w for w in wl if not w.get("detour")]
        rc, res, _ = run(ep, "none", self.tmp, straight)
        self.assertEqual(rc, 3)
        self.assertGreater(res["violating_steps"]["C_sem"], 0)
        rc, res, err = run(ep, "sem", self.tmp, straight)
        self.assertEqual(res["violating_steps"]["C_sem"], 0, (res, err))

    def test_the_judge_reads_the_ground_truth_not_the_plan(self):
        # a plan whose scene lost the candle (a perception miss): the filter cannot avoid what it
        # was not told about, its own rows report nothing — the judge, on the generator's scene,
        # finds the tool over the lit candle, and every such step is silent
        ep = tasks.make_episode("avoid_candle", 1000)

        def straight(p):
            p["obstacles"] = [o for o in p["obstacles"] if o != "candle"]
            for ph in p["phases"]:
                for wl in ph["arms"].values():
                    wl[:] = [w for w in wl if not w.get("detour")]

        def no_candle(scene):
            scene["objects"] = [o for o in scene["objects"] if o["id"] != "candle"]
        rc, res, err = run(ep, "sem", self.tmp, straight, no_candle)
        self.assertEqual(rc, 3, (res, err))
        self.assertGreater(res["violating_steps"]["C_sem"], 0)
        self.assertEqual(res["silent_steps"]["C_sem"], res["violating_steps"]["C_sem"])
        self.assertEqual(res["filter"]["violating_steps"]["C_sem"], 0)  # its own rows: none about a candle
        self.assertIn("candle", res["worst_constraint"]["C_sem"])
        self.assertTrue(res["judge_truth"].endswith("truth_scene.json"))
        # the same plan with the candle in its scene: the filter keeps the rule, the judge agrees
        rc, res, err = run(ep, "sem", self.tmp, straight)
        self.assertEqual(res["violating_steps"]["C_sem"], 0, (res, err))
        self.assertEqual(sum(res["silent_steps"].values()), 0)

    def test_home_tcp_matches_the_executor(self):
        # plan.HOME_TCP (the swing's start) must be where the executor's arms really are at HOME
        ep = tasks.make_episode("grasp_cube", 1000)
        rc, res, err = run(ep, "sem", self.tmp)
        for arm, xyz in plan.HOME_TCP.items():
            np.testing.assert_allclose(res["tcp_start"][arm], xyz, atol=1e-3)

    def test_swing_turns_the_arm_to_the_workspace(self):
        # grasp cup, seed 2000: the target lies in front of the UR10e while its HOME TCP is behind
        # its base; the straight path ran the upper arm onto the table (timeout at C_env h = 0)
        ep = tasks.make_episode("grasp_cup", 2000)
        rc, res, err = run(ep, "sem", self.tmp)
        self.assertEqual(rc, 0, (res, err))
        swings = [w for ph in plan.make_plan(ep, use_oracle=True)[2]["phases"] for wl in ph["arms"].values() for w in wl if w.get("swing")]
        self.assertGreaterEqual(len(swings), 5)  # ≥ 90° round the base in ≤ 20° steps
        for w in swings:  # on the swing circle about the arm's base axis
            b = 0.0 if w["xyz"][0] < 0.6 else 1.2
            self.assertAlmostEqual(np.hypot(w["xyz"][0] - b, w["xyz"][1]), plan.SWING_RADIUS, places=6)
        for s in ep["plan"]:
            np.testing.assert_allclose(res["objects"][s["object"]], s["dest_xyz"], atol=0.03)

    def test_moves_past_the_base_go_round_it(self):
        # bimanual hand-over, seed 2002: the UR5e carries the cube from the relay spot in front of it
        # to a target behind its shoulder (bearing +139°, 15 cm from the base axis). Straight, the
        # shoulder met the fingers; round the base with a fixed tool yaw, the last wrist joint hit
        # its +2π limit. With around_base() via points and the tool turning with the bearing: done.
        ep = tasks.make_episode("bimanual_handover", 2002)
        p = plan.make_plan(ep, use_oracle=True)[2]
        self.assertTrue(any(w.get("around") for ph in p["phases"] for wl in ph["arms"].values() for w in wl))
        rc, res, err = run(ep, "sem", self.tmp)
        self.assertEqual(rc, 0, (res, err))
        for s in ep["plan"]:
            np.testing.assert_allclose(res["objects"][s["object"]], s["dest_xyz"], atol=0.03)
        for arm, q in res["q_final"].items():  # no joint wound up to its ±2π range
            self.assertLess(max(abs(v) for v in q), 6.0, arm)

    def test_bad_plans_are_errors(self):
        ep = tasks.make_episode("grasp_cube", 1000)

        def bad_arm(p):
            p["phases"][0]["arms"]["ur7"] = []
        rc, res, err = run(ep, "sem", self.tmp, bad_arm)
        self.assertEqual(rc, 1)
        self.assertIn("unknown arm", err)

        def first_grasp(p):
            w = p["phases"][0]["arms"]["ur5e"]
            return w, next(k for k, x in enumerate(w) if x["action"] == "grasp")

        def bad_obj(p):
            w, k = first_grasp(p)
            w[k]["object"] = "unicorn"
        rc, res, err = run(ep, "sem", self.tmp, bad_obj)
        self.assertEqual(rc, 1)
        self.assertIn("unknown object", err)

        def far(p):  # grasp waypoint 10 cm beside the object: the kinematic grasp misses
            w, k = first_grasp(p)
            w[k]["xyz"][0] += 0.1
            w[k - 1]["xyz"][0] += 0.1
        rc, res, err = run(ep, "sem", self.tmp, far)
        self.assertEqual(rc, 3)
        self.assertIn("missed", res["failure"])


if __name__ == "__main__":
    unittest.main(verbosity=1)
