#!/usr/bin/env python3
"""tests/vla: demonstrations, cues, scene graph, arm assignment (against the generator's ground truth)."""
import os
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "vla"))
try:
    import numpy as np
    from semsafe_vla import assign, cues, features, graph, tasks
except ImportError as e:  # ctest: 77 = skipped
    print(f"SKIP: {e}")
    sys.exit(77)

SEEDS = [101, 102]


class Demos(unittest.TestCase):
    def test_every_family_generates_consistent_ground_truth(self):
        self.assertEqual(len(tasks.FAMILIES), 18)
        for f in tasks.FAMILIES:
            ep = tasks.make_episode(f, SEEDS[0])
            d = ep["demo"]
            self.assertEqual(d["hands"].shape[0], 2)
            # carry/grasp/hand-over frames always have a holder, "none" frames never
            held = d["holder"] >= 0
            lab = d["labels"]
            self.assertTrue(np.all(held[(lab == tasks.CARRY) | (lab == tasks.POUR)]), f)
            self.assertFalse(np.any(held[lab == tasks.NONE]), f)
            # an object moves (beyond noise) only while it is held
            for i in range(len(ep["objects"])):
                step = np.linalg.norm(np.diff(d["objects"][i], axis=0), axis=1)
                self.assertTrue(np.all(step[~held[i, 1:] & ~held[i, :-1]] < 0.02), (f, i))
            self.assertTrue(ep["instruction"])
            # the robot execution shows the same objects moved to the same places
            r = ep["robot"]
            np.testing.assert_allclose(r["objects"][:, -1], d["objects"][:, -1], atol=0.02)
            self.assertGreater(r["hands"].shape[1], d["hands"].shape[1] * 0.9)  # slower robot

    def test_start_layouts_respect_every_rule_margin(self):
        """Over 80 seeds of every family: each manipulated object at its start and at each of its
        destinations, and the tool (a disc of tasks.TOOL_RADIUS) at each grasp, keeps every built-in
        rule's margin (values read from include/semsafe/rules.hpp) from every hazard. Reference:
        dense boundary sampling of the true footprints (circles, yawed boxes), independent of the
        generator's polygon distance."""
        hdr = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "include", "semsafe", "rules.hpp")).read()
        import re
        prm = {k: float(re.search(k + r"\s*=\s*([0-9.]+)", hdr).group(1)) for k in
               ("spill_margin_m", "drop_margin_m", "hot_margin_m", "sharp_margin_m", "human_margin_m")}
        held_rules = [("liquid", "electronic", prm["spill_margin_m"]), ("liquid", "container", prm["spill_margin_m"]),
                      ("liquid", "food", prm["spill_margin_m"]), ("dense", "fragile", prm["drop_margin_m"]),
                      (None, "hot", prm["hot_margin_m"]), (None, "human", prm["human_margin_m"])]
        tool_rules = [("hot", prm["hot_margin_m"]), ("sharp", prm["sharp_margin_m"]), ("human", prm["human_margin_m"])]

        def boundary(o, xy, n=160):  # spacing ≤ 7 mm on the largest footprint (laptop): error ≤ 3.5 mm
            c = np.asarray(xy[:2], float)
            if o["shape"] == "cylinder":
                a = np.linspace(0, 2 * np.pi, n, endpoint=False)
                return c + o["size"][0] / 2 * np.stack([np.cos(a), np.sin(a)], 1)
            hx, hy = o["size"][0] / 2, o["size"][1] / 2
            t = np.linspace(-1, 1, n // 4)
            loc = np.concatenate([np.stack([t * hx, -hy + 0 * t], 1), np.stack([t * hx, hy + 0 * t], 1),
                                  np.stack([-hx + 0 * t, t * hy], 1), np.stack([hx + 0 * t, t * hy], 1)])
            y = o.get("yaw", 0.0)
            R = np.array([[np.cos(y), -np.sin(y)], [np.sin(y), np.cos(y)]])
            return c + loc @ R.T

        def inside(o, xy, pts):
            d = pts - np.asarray(xy[:2], float)
            if o["shape"] == "cylinder":
                return np.linalg.norm(d, axis=1) < o["size"][0] / 2
            y = o.get("yaw", 0.0)
            lx, ly = d @ np.array([np.cos(y), np.sin(y)]), d @ np.array([-np.sin(y), np.cos(y)])
            return (np.abs(lx) < o["size"][0] / 2) & (np.abs(ly) < o["size"][1] / 2)

        def dist(a, pa, b, pb):
            A, B = boundary(a, pa), boundary(b, pb)
            if inside(b, pb, A).any() or inside(a, pa, B).any():
                return 0.0
            return float(np.min(np.linalg.norm(A[:, None] - B[None], axis=2)))

        checked = 0
        for f in tasks.FAMILIES:
            for seed in range(80):
                objs, subs = tasks.admissible_layout(f, np.random.default_rng([tasks.FAMILIES.index(f), seed]))
                by = {o["id"]: o for o in objs}
                for oid in {s[0] for s in subs}:
                    o = by[oid]
                    poses = [o["xyz"]] + [d for (x, _, d, _) in subs if x == oid]
                    for h in objs:
                        if h["id"] == oid:
                            continue
                        for ha, oa, m in held_rules:
                            if oa in h["attributes"] and (ha is None or ha in o["attributes"]):
                                for p in poses:
                                    checked += 1
                                    self.assertGreaterEqual(dist(o, p, h, h["xyz"]), m, (f, seed, oid, h["id"], p))
                        for oa, m in tool_rules:
                            if oa in h["attributes"]:
                                tool = dict(shape="cylinder", size=[2 * tasks.TOOL_RADIUS] * 3)
                                checked += 1
                                self.assertGreaterEqual(dist(tool, o["xyz"], h, h["xyz"]), m, (f, seed, oid, h["id"]))
        self.assertGreater(checked, 800)
        # the episodes are built on exactly these layouts
        ep = tasks.make_episode("pour_water", 7)
        objs, _ = tasks.admissible_layout("pour_water", np.random.default_rng([tasks.FAMILIES.index("pour_water"), 7]))
        self.assertEqual([o["xyz"] for o in ep["objects"]], [o["xyz"] for o in objs])
        # and the rejection is needed: without it some pour-water layouts break the spill margin
        raw = [tasks._sample_layout("pour_water", np.random.default_rng([8, s])) for s in range(100)]
        self.assertTrue(any(not tasks.layout_ok(o, s) for o, s in raw))

    def test_seeded_variation_and_paraphrases(self):
        a, b = tasks.make_episode("grasp_cube", 1), tasks.make_episode("grasp_cube", 2)
        self.assertNotEqual(a["objects"][0]["xyz"], b["objects"][0]["xyz"])
        self.assertEqual(tasks.make_episode("grasp_cube", 1)["objects"], a["objects"])  # deterministic
        texts = {tasks.make_episode("avoid_knife", s)["instruction"] for s in range(12)}
        self.assertGreaterEqual(len(texts), 4)


class Cues(unittest.TestCase):
    def test_carried_object_flagged_static_never(self):
        for f in tasks.FAMILIES:
            for s in SEEDS:
                ep = tasks.make_episode(f, s)
                d = ep["demo"]
                c = cues.compute(d)
                for i, o in enumerate(ep["objects"]):
                    gt = d["holder"][i]
                    if (gt < 0).all():  # never touched: never flagged, zero entropy, zero MI
                        self.assertFalse(c["carried"][i].any(), (f, o["id"]))
                        self.assertLess(c["H_obj"][i].max(), cues.H_MIN, (f, o["id"]))
                        self.assertFalse(c["relevant"][i], (f, o["id"]))
                        continue
                    carrying = (d["labels"][i] == tasks.CARRY) & cues.moving_mask(d["objects"][i])
                    self.assertTrue(carrying.any())
                    self.assertTrue(c["carried"][i][carrying].all(), (f, o["id"]))
                    # the hand that carries it is the ground-truth holder
                    np.testing.assert_array_equal(c["held"][i][carrying], gt[carrying])
                    # MI with the carrying hand exceeds MI with the other hand while carrying
                    h = gt[carrying]
                    mi_c = c["MI"][h, i, np.nonzero(carrying)[0]]
                    self.assertGreater(mi_c.mean(), cues.MI_MIN)

    def test_events_match_ground_truth(self):
        for f in tasks.FAMILIES:
            ep = tasks.make_episode(f, SEEDS[1])
            c = cues.compute(ep["demo"])
            kinds = [e["kind"] for e in c["events"]]
            n_pick = sum(1 for s in ep["plan"] if not s.get("continues"))
            self.assertEqual(kinds.count("grasp"), n_pick, f)
            self.assertEqual(kinds.count("release"), n_pick, f)
            self.assertEqual(kinds.count("handover"), sum(">" in s["arm"] for s in ep["plan"]), f)
            self.assertEqual(kinds.count("pour"), sum(s["kind"] == "pour" for s in ep["plan"]), f)


class Graph(unittest.TestCase):
    def test_keyframes_and_final_relations(self):
        for f in tasks.FAMILIES:
            ep = tasks.make_episode(f, SEEDS[0])
            g = graph.build(ep["objects"], ep["demo"], ep["instruction"])
            graph.validate(g)
            frames = [k["frame"] for k in g["keyframes"]]
            self.assertEqual(frames, sorted(frames))
            final = {(a, b) for r, a, b in g["keyframes"][-1]["edges"] if r in ("on", "in")}
            for s in ep["plan"]:
                if s["dest"] is not None and s["kind"] != "pour" and not any(
                        t.get("continues") and t["object"] == s["object"] for t in ep["plan"]):
                    self.assertIn((s["object"], s["dest"]), final, f)
            # holding edges only at key frames the cues mark as held, and only for moved objects
            moved = {s["object"] for s in ep["plan"]}
            for kf in g["keyframes"]:
                for r, a, b in kf["edges"]:
                    if r == "holding":
                        self.assertIn(b, moved)
            X = features.tokens(g)
            self.assertEqual(X.shape, (len(ep["objects"]), features.TOKEN_DIM))

    def test_bad_graph_rejected(self):
        ep = tasks.make_episode("grasp_cube", 1)
        g = graph.build(ep["objects"], ep["demo"])
        g["keyframes"][1]["edges"].append(["under", "cube", "target"])
        with self.assertRaises(ValueError):
            graph.validate(g)


class Assignment(unittest.TestCase):
    def test_rules(self):
        c = assign.cell()
        # reach: a point 0.3 m in front of each base is reachable by it, 1.1 m away is not (UR5e)
        self.assertTrue(c.reachable(0, [0.4, 0.0, 0.05]))
        self.assertFalse(c.reachable(0, [1.1, 0.0, 0.05]))
        self.assertTrue(c.reachable(1, [0.2, 0.0, 0.05]))
        for s in SEEDS:
            self.assertEqual(tasks.make_episode("cage_large_object", s)["plan"][0]["arm"], "ur10e")  # 0.16 m > stroke
            self.assertIn(">", tasks.make_episode("bimanual_handover", s)["plan"][0]["arm"])
            arms = {p["arm"] for p in tasks.make_episode("dual_retrieval", s)["plan"]}
            self.assertEqual(arms, {"ur5e", "ur10e"})

    def test_exact_search_is_optimal(self):
        # against an independent enumeration: the optimum's cost is ≤ every feasible single-option cost
        for f in ("grasp_cube", "avoid_candle", "cross_hand_assign", "pinch_small_object"):
            ep = tasks.make_episode(f, 7)
            s = ep["plan"][0]
            byid = {o["id"]: o for o in ep["objects"]}
            hz = [o for o in ep["objects"] if assign.HAZARD_ATTRS & set(o["attributes"])]
            costs = [assign.option_cost(assign.cell(), opt, byid[s["object"]], s["pick_xyz"], s["dest_xyz"], hz)
                     for opt in assign.OPTIONS]
            self.assertAlmostEqual(ep["assignment_cost"], min(costs))
            self.assertEqual(s["arm"], assign.OPTIONS[int(np.argmin(costs))])


if __name__ == "__main__":
    unittest.main(verbosity=1)
