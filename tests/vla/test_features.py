#!/usr/bin/env python3
"""tests/vla: the C++ featuriser and planner path (semsafe-vla-graph-plan) against the Python
featuriser (features.tokens) and the torch planner, on graph.json files of every task family.

usage: test_features.py <semsafe-vla-graph-plan> <models>
"""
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
    from semsafe_vla import features, graph, plan, tasks
except ImportError as e:
    print(f"SKIP: {e}")
    sys.exit(77)

TOOL, MODELS = sys.argv[1], sys.argv[2]
del sys.argv[1:3]
CELL = os.path.join(MODELS, "cells", "dual_ur.json")


def cxx(args):
    r = subprocess.run([TOOL] + args + ["--cell", CELL], capture_output=True, text=True, timeout=60)
    return r.returncode, (json.loads(r.stdout) if r.returncode == 0 else None), r.stderr


class Features(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="vla_feat_")
        cls.graphs = []
        for f in tasks.FAMILIES:
            for seed in (1003, 2001):
                ep = tasks.make_episode(f, seed)
                g = graph.build(ep["objects"], ep["demo"], ep["instruction"])
                p = os.path.join(cls.tmp, f"{f}_{seed}.json")
                graph.save(g, p)
                cls.graphs.append((f, seed, ep, p))

    def test_tokens_equal_python_on_every_family(self):
        worst = 0.0
        for f, seed, ep, p in self.graphs:
            g = graph.load(p)
            for ng in (False, True):
                rc, out, err = cxx([p] + (["--no-graph"] if ng else []))
                self.assertEqual(rc, 0, err)
                X = features.tokens(g, no_graph=ng)
                self.assertEqual(out["ids"], [n["id"] for n in g["nodes"] if n["type"] == "object"])
                C = np.array(out["tokens"])
                self.assertEqual(C.shape, X.shape)
                worst = max(worst, float(np.abs(C - X).max()))
                np.testing.assert_allclose(C, X, rtol=0, atol=1e-12, err_msg=f"{f} {seed} no_graph={ng}")
        self.assertGreater(len(self.graphs), 30)
        print(f"max |C++ − Python| over {2 * len(self.graphs)} token matrices: {worst:.3g}")

    def test_cxx_plans_from_graph_json_like_torch(self):
        import torch
        pred = plan.Predictor()
        for f, seed, ep, p in self.graphs[::5]:
            g = graph.load(p)
            ids = pred.vocab.encode(g["instruction"])
            v = torch.as_tensor(pred.model_mod.render(ep["demo"], ep["objects"], "human"), dtype=torch.float32)[None]
            with torch.no_grad():
                vid = pred.vs.pooled(v, pred.text([ids])).double()
            vp = os.path.join(self.tmp, f"{f}_{seed}_video.json")
            with open(vp, "w") as fh:
                json.dump(vid[0].tolist(), fh)
            rc, out, err = cxx([p, "--weights", os.path.join(plan.DEFAULT_WEIGHTS, "planner.json"), "--video", vp])
            self.assertEqual(rc, 0, err)
            fam, roles, arms = pred(ep["objects"], ep["demo"], g["instruction"], g)
            self.assertEqual(out["family"], fam, (f, seed))
            self.assertEqual(out["roles"], [features.ROLES[r] for r in roles], (f, seed))
            mani = [i for i, r in enumerate(roles) if r == 1]
            self.assertEqual([out["arms"][i] for i in mani], [plan.assign.OPTIONS[arms[i]] for i in mani], (f, seed))

    def test_bad_graphs_are_errors(self):
        f, seed, ep, p = self.graphs[0]
        g = graph.load(p)
        for mutate, msg in ((lambda g: g["nodes"][2].__setitem__("kind", "unicorn"), "unknown kind"),
                            (lambda g: g["nodes"][2].__setitem__("attributes", ["radioactive"]), "unknown attribute"),
                            (lambda g: g["keyframes"][0]["positions"].pop(g["nodes"][2]["id"]), "no key-frame position"),
                            (lambda g: g.__setitem__("format", "x"), "format")):
            h = json.loads(json.dumps(g))
            mutate(h)
            q = os.path.join(self.tmp, "bad.json")
            with open(q, "w") as fh:
                json.dump(h, fh)
            rc, out, err = cxx([q])
            self.assertEqual(rc, 1, err)
            self.assertIn(msg, err)
        rc, out, err = cxx([os.path.join(self.tmp, "missing.json")])
        self.assertEqual(rc, 1)
        self.assertIn("cannot open", err)


if __name__ == "__main__":
    unittest.main(verbosity=1)
