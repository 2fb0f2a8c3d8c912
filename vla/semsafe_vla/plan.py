"""semsafe-plan: demonstration + instruction → behaviour tree, per-arm waypoints, arm assignment and
the scene the filter consumes.

    semsafe-plan --family avoid_candle --seed 1000 --out plans/ep      # generate a demo and plan it
    semsafe-plan --episode ep.json --instruction "..." --out plans/ep  # a saved episode (--save-episode)
    options: --weights vla/weights [--no-graph] [--oracle]

Writes <out>/graph.json (semsafe.vla.graph/1), <out>/tree.xml (BehaviorTree.CPP v4, checked),
<out>/plan.json (semsafe.vla.plan/1: phases of per-arm Cartesian waypoints for semsafe-vla-exec,
the arm assignment, the predicted task family and the learned-vs-exact assignment comparison) and
<out>/scene.json (semsafe.scene/1). The plan's waypoints come from ticking the tree with the
executor in bt.py: each child of the main Sequence is one phase.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

from . import assign, bt, features, graph, tasks

CARRY_DZ = 0.12   # approach / retreat height above pick and place TCP poses [m]
# Start posture of both arms [rad], as semsafe-demo and semsafe-control-node --plant sim.
HOME = [0.0, -1.6, 1.6, -1.6, -1.6, 0.0] * 2
# The TCP at HOME (world, m), as semsafe-vla-exec reports it (tcp_start; tests/vla/test_exec.py
# checks these to 1 mm). At HOME both arms face AWAY from the shared workspace: the TCP is behind
# its base. A straight resolved-rate path from there to a target in front runs the arm through its
# own base column (upper arm onto the table, wrist onto the tool; the filter then holds it at
# C_env / C_self h = 0 and the waypoint times out). So the first time an arm moves, the plan
# swings it round its base first (swing()).
HOME_TCP = {"ur5e": [-0.48123, -0.10237, 0.28464], "ur10e": [1.88153, 0.16607, 0.52032]}
SWING_RADIUS, SWING_Z, SWING_STEP_DEG = 0.50, 0.35, 20.0


def swing(c, arm, first_xyz):
    """Posture-aware via points: from the arm's HOME TCP round its base on a circle (radius
    SWING_RADIUS about the base axis, height SWING_Z, one point every ≤ 20°, the shorter way) to
    the bearing of its first target, so the base joint turns the arm towards the workspace before
    the task path starts. Pass-through points (tol 5 cm)."""
    b = c.arms[c.index(arm)]["base"]
    h = HOME_TCP[arm]
    a0 = math.atan2(h[1] - b[1], h[0] - b[0])
    a1 = math.atan2(first_xyz[1] - b[1], first_xyz[0] - b[0])
    d = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    n = max(1, int(math.ceil(abs(d) / math.radians(SWING_STEP_DEG))))
    return [{"xyz": [float(b[0] + SWING_RADIUS * math.cos(a0 + d * k / n)), float(b[1] + SWING_RADIUS * math.sin(a0 + d * k / n)), SWING_Z],
             "action": "move", "tol_m": 0.05, "swing": True} for k in range(1, n + 1)]


# a straight move that passes closer than AROUND_MIN_M to its arm's base axis while its bearing about
# the base turns by more than AROUND_MIN_TURN_DEG goes round the base (moves from or to a hazard
# detour point are left as the detour made them)
AROUND_MIN_M, AROUND_MIN_TURN_DEG = 0.30, 60.0


def around_base(c, arm, a, b):
    """Via points that take a move a → b round the arm's base instead of past its base column (the
    shoulder would meet the tool): when the horizontal segment passes within AROUND_MIN_M of the
    base axis and the bearing turns by ≥ AROUND_MIN_TURN_DEG, points ≤ 20° apart on the arc of radius max(SWING_RADIUS, |a|, |b|) about the base
    (capped at 0.6 m), at the higher of the two heights, the shorter way from a's bearing to b's."""
    base = c.arms[c.index(arm)]["base"]
    a0 = math.atan2(a[1] - base[1], a[0] - base[0])
    d = (math.atan2(b[1] - base[1], b[0] - base[0]) - a0 + math.pi) % (2 * math.pi) - math.pi
    if assign._seg_dist(base[:2], a[:2], b[:2]) >= AROUND_MIN_M or abs(d) < math.radians(AROUND_MIN_TURN_DEG):
        return []
    ra, rb = math.hypot(a[0] - base[0], a[1] - base[1]), math.hypot(b[0] - base[0], b[1] - base[1])
    r = min(0.6, max(SWING_RADIUS, ra, rb))
    n = int(math.ceil(abs(d) / math.radians(SWING_STEP_DEG)))
    z = max(a[2], b[2])
    return [{"xyz": [float(base[0] + r * math.cos(a0 + d * k / n)), float(base[1] + r * math.sin(a0 + d * k / n)), float(z)],
             "action": "move", "tol_m": 0.05, "around": True} for k in range(1, n)]


def add_swings(c, phases):
    """Prepends swing() to each arm's first non-empty waypoint list, and around_base() via points to
    every move that would pass the arm's base column."""
    seen = set()
    for ph in phases:
        for arm, wl in ph["arms"].items():
            if not wl:
                continue
            out = [] if arm in seen else swing(c, arm, wl[0]["xyz"])
            seen.add(arm)
            for w in wl:
                if out and not w.get("swing") and not w.get("detour") and not out[-1].get("detour"):
                    out += around_base(c, arm, out[-1]["xyz"], w["xyz"])
                out.append(w)
            wl[:] = out
    return phases
HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_WEIGHTS = os.path.normpath(os.path.join(HERE, "..", "weights"))


def scene_json(objects, name="vla"):
    objs = []
    for o in objects:
        if o["shape"] == "cylinder":
            poly = {"cylinder": {"radius": o["size"][0] / 2, "height": o["size"][2]}}
        else:
            poly = {"box": {"size": list(o["size"])}}
        objs.append({"id": o["id"], "label": o["label"], "attributes": list(o["attributes"]),
                     "pose": {"xyz": list(o["xyz"]), "rpy": [0, 0, o.get("yaw", 0.0)]}, "polyhedron": poly})
    return {"format": "semsafe.scene/1", "name": name, "arms": ["ur5e", "ur10e"], "objects": objs}


class Predictor:
    """The trained planner (torch) and the frozen video stack that gives its video token."""

    def __init__(self, weights=DEFAULT_WEIGHTS, no_graph=False):
        from . import hralign, model
        self.model_mod = model
        self.net, self.vocab, self.doc = model.load_planner(
            os.path.join(weights, "planner_nograph.json" if no_graph else "planner.json"))
        self.text = self.net.text
        self.vs, _, _ = hralign.load(os.path.join(weights, "video.json"))
        self.no_graph = no_graph

    def __call__(self, objects, demo, instruction, g):
        import torch
        ids = self.vocab.encode(instruction)
        X = torch.as_tensor(features.tokens(g, no_graph=self.no_graph))[None]
        v = torch.as_tensor(self.model_mod.render(demo, objects, "human"), dtype=torch.float32)[None]
        with torch.no_grad():
            vid = self.vs.pooled(v, self.text([ids])).double()
            f, r, a = self.net([ids], X, torch.ones(1, X.shape[1], dtype=torch.bool), vid)
        self.last_video = vid[0].tolist()  # the frozen video feature h̄ (written as video_feature.json)
        return (tasks.FAMILIES[int(f[0].argmax())], r[0].argmax(1).numpy().tolist(), a[0].argmax(1).numpy().tolist())


def oracle(ep):
    role, arm = features.targets(ep)
    return ep["family"], role.tolist(), [max(0, int(x)) for x in arm]


def _tcp(c, arm, centre, lift=None):
    """TCP position that holds an object centred at `centre`: the TCP stays `lift` above the centre,
    by default just enough for the tool to clear the table when the object sits on it."""
    if lift is None:
        lift = max(0.0, c.arms[c.index(arm)]["clearance"] - centre[2])
    return [centre[0], centre[1], centre[2] + lift]


# setpoint speed while a sharp or human hazard is in the scene: the filter's speed_near rows bound
# each TCP velocity axis by v_max/√3 (0.10/√3 = 0.058 m/s for knives), so the nominal stays below it
SLOW_MPS = 0.045


def _clearance(h):
    """Horizontal clearance a detour keeps from a hazard's footprint: the built-in rule's margin
    (rules.hpp RuleBaseParams) plus the largest tool capsule radius (0.075 m) and 3 cm."""
    a = set(h["attributes"])
    m = 0.15 if "hot" in a else (0.10 if "human" in a else 0.05)
    return m + 0.075 + 0.03


def detour(c, arm, a, b, hazards, held):
    """Via points (xy at carry height) that take the straight carry a → b around each hazard whose
    footprint (inflated by the held object's half width and the rule clearance) it would cross."""
    vias = []
    r_held = 0.5 * max(held["size"][0], held["size"][1])
    for h in hazards:
        hx = np.asarray(h["xyz"][:2], float)
        r = 0.5 * math.hypot(h["size"][0], h["size"][1]) + r_held + _clearance(h)
        if assign._seg_dist(hx, a, b) >= r:
            continue
        ab = np.asarray(b[:2], float) - np.asarray(a[:2], float)
        nrm = np.array([-ab[1], ab[0]]) / (np.linalg.norm(ab) + 1e-12)
        best = None
        for sgn in (1.0, -1.0):
            v = hx + sgn * nrm * r
            p = [float(v[0]), float(v[1]), a[2]]
            m = c.reach_margin(c.index(arm), p)
            if best is None or m > best[0]:
                best = (m, p)
        vias.append(best[1])
    return [dict(xyz=v, detour=True) for v in vias]


def compose(objects, g, family, roles, arms, use_graph=True):
    """Plan steps for bt.write from the predicted family, roles and arm options."""
    c = assign.cell()
    ids = [o["id"] for o in objects]
    obs = g["keyframes"][0]["positions"]
    byid = {o["id"]: o for o in objects}
    man = [i for i, r in enumerate(roles) if r == 1]
    dests = [i for i, r in enumerate(roles) if r == 2]
    if use_graph:  # temporal order of the demonstrated grasps
        order = []
        for kf in g["keyframes"]:
            ev = kf.get("event")
            if ev and ev["kind"] == "grasp" and ids.index(ev["object"]) in man and ids.index(ev["object"]) not in order:
                order.append(ids.index(ev["object"]))
        man = order + [i for i in man if i not in order]
    final = {a: b for r, a, b in g["keyframes"][-1]["edges"] if r in ("on", "in")} if use_graph else {}

    def dest_for(i):
        o = objects[i]
        if o["id"] in final and ids.index(final[o["id"]]) in dests:
            return ids.index(final[o["id"]])
        same = [d for d in dests if objects[d]["colour"] == o["colour"] and o["colour"] != "none"]
        if same:
            return same[0]
        rest = [d for d in dests if d != i]
        return rest[0] if rest else None

    steps = []
    parallel = family == "dual_retrieval"
    hazards = [objects[i] for i, r in enumerate(roles) if r == 3]
    slow = any({"sharp", "human"} & set(h["attributes"]) for h in hazards)
    for i in man:
        o = objects[i]
        oid = o["id"]
        p = [float(v) for v in obs[oid]]
        p[2] = o["size"][2] / 2
        d = dest_for(i)
        if d is None:
            continue
        dob = objects[d]
        opt = assign.OPTIONS[arms[i]]
        if family == "pour_water":
            bowl = dob["xyz"]
            pour = [bowl[0], bowl[1], 0.20]
            put = [bowl[0], bowl[1] + 0.16, o["size"][2] / 2]
            a = opt.split(">")[0]
            t_pick = _tcp(c, a, p)
            lift = t_pick[2] - p[2]  # the object hangs this far below the TCP once grasped
            t_pour, t_put = _tcp(c, a, pour, lift), _tcp(c, a, put, lift)
            up = np.add(t_pick, [0, 0, CARRY_DZ]).tolist()
            steps.append(dict(object=oid, kind="pour", parallel=False, slow=slow, legs=[dict(
                arm=a, check=[t_pick, t_pour], approach=up, grasp=t_pick,
                via=detour(c, a, up, t_pour, hazards, o) + [list(t_pour)], release=None, after=[])]))
            steps.append(dict(object=oid, kind="put_down", parallel=False, legs=[dict(
                arm=a, check=[t_put], grasp=None, via=[np.add(t_put, [0, 0, CARRY_DZ]).tolist()], release=t_put,
                after=[np.add(t_put, [0, 0, CARRY_DZ]).tolist(), tasks.REST[c.index(a)].tolist()])]))
            break
        place = [dob["xyz"][0], dob["xyz"][1], dob["size"][2] + o["size"][2] / 2]
        if ">" in opt:
            a, b = opt.split(">")
            relay = assign.relay_spot(p, place)
            # executed relay: at least 0.2 m off the x axis (straight in front of a base the UR5e's
            # wrist folds onto its tool at this height)
            ry = relay[1] if abs(relay[1]) >= 0.2 else (0.2 if relay[1] >= 0 else -0.2)
            relay = [relay[0], ry, o["size"][2] / 2]
            legs = [(a, p, relay), (b, relay, place)]
        else:
            legs = [(opt, p, place)]
        for k, (arm, src, dst) in enumerate(legs):
            t_src = _tcp(c, arm, src)
            t_dst = _tcp(c, arm, dst, t_src[2] - src[2])
            up, down = np.add(t_src, [0, 0, CARRY_DZ]).tolist(), np.add(t_dst, [0, 0, CARRY_DZ]).tolist()
            steps.append(dict(object=oid, kind="handover" if len(legs) > 1 else "pick_place", parallel=parallel, slow=slow, legs=[dict(
                arm=arm, check=[t_src, t_dst], approach=up, grasp=t_src,
                via=detour(c, arm, up, down, hazards, o) + [down], release=t_dst,
                after=[np.add(t_dst, [0, 0, CARRY_DZ]).tolist(), tasks.REST[c.index(arm)].tolist()])]))
    return steps


def phases_from_trace(phases, slow=False):
    out = []
    for k, ph in enumerate(phases):
        arms = {}
        for arm, acts in ph.items():
            wl = []
            for tag, a in acts:
                w = {"xyz": bt.parse_vec(a["target"]), "action": {"MoveTo": "move", "Grasp": "grasp", "Release": "release"}[tag]}
                if tag != "MoveTo":
                    w["object"] = a["object"]
                if slow:
                    w["speed_mps"] = SLOW_MPS
                if a.get("name") == "detour":
                    w["detour"] = True
                    w["tol_m"] = 0.10  # a pass-through point: the filter may keep the TCP off it
                wl.append(w)
            arms[arm] = wl
        out.append({"name": f"phase{k}", "arms": arms})
    return out


def make_plan(ep, predictor=None, instruction=None, use_oracle=False):
    """Everything semsafe-plan writes, as dicts/strings: graph, tree XML, plan JSON, scene JSON."""
    objects = ep["objects"]
    instruction = instruction or ep["instruction"]
    g = graph.build(objects, ep["demo"], instruction)
    if use_oracle:
        family, roles, arms = oracle(ep)
        use_graph = True
    else:
        family, roles, arms = predictor(objects, ep["demo"], instruction, g)
        use_graph = not predictor.no_graph
    steps = compose(objects, g, family, roles, arms, use_graph)
    xml = bt.write(steps, family)
    ok, phases = bt.execute(xml, bt.World(assign.cell()))
    learned = {objects[i]["id"]: assign.OPTIONS[arms[i]] for i, r in enumerate(roles) if r == 1}
    exact = {}
    for s in ep.get("plan", []):
        exact.setdefault(s["object"], s["arm"])
    plan = {"format": "semsafe.vla.plan/1", "scene": "scene.json", "family": family, "instruction": instruction,
            "tree_ok": bool(ok), "obstacles": [objects[i]["id"] for i, r in enumerate(roles) if r == 3],
            "home": HOME, "speed_mps": 0.2, "tol_m": 0.02, "grasp_tol_m": 0.02, "grasp_reach_m": 0.12,
            "assignment": {"learned": learned, "exact_search": exact, "agree": learned == exact if exact else None},
            "phases": add_swings(assign.cell(), phases_from_trace(phases, any(st.get("slow") for st in steps))) if ok else []}
    # the kinematic grasp's 3-D reach covers every planned grasp offset (TCP above the object's
    # centre; up to 0.12 m for the BarrettHand over a flat object) plus the 2 cm waypoint tolerance
    centres = {o["id"]: o["xyz"] for o in objects}
    offs = [math.dist(w["xyz"], centres[w["object"]]) for ph in plan["phases"] for wl in ph["arms"].values() for w in wl
            if w["action"] == "grasp" and w["object"] in centres]
    plan["grasp_reach_m"] = round(max([0.12] + [d + plan["tol_m"] for d in offs]), 4)
    return g, xml, plan, scene_json(objects, f"{ep.get('family', 'demo')}_{ep.get('seed', 0)}")


def write_plan(out_dir, g, xml, plan, scene):
    os.makedirs(out_dir, exist_ok=True)
    graph.save(g, os.path.join(out_dir, "graph.json"))
    with open(os.path.join(out_dir, "tree.xml"), "w") as f:
        f.write(xml + "\n")
    with open(os.path.join(out_dir, "plan.json"), "w") as f:
        json.dump(plan, f, indent=1)
    with open(os.path.join(out_dir, "scene.json"), "w") as f:
        json.dump(scene, f, indent=1)


def write_truth(out_dir, ep):
    """The judge's ground truth, straight from the task generator (never from a plan): writes
    <out_dir>/truth_scene.json and returns the semsafe-vla-exec arguments that judge against it
    (--truth-scene, and --truth-obstacles with the episode's hazard objects)."""
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "truth_scene.json")
    with open(path, "w") as f:
        json.dump(scene_json(ep["objects"], f"truth_{ep.get('family', 'demo')}_{ep.get('seed', 0)}"), f, indent=1)
    hazards = [o["id"] for o in ep["objects"] if o["kind"] in tasks.HAZARD_KINDS]
    return ["--truth-scene", path, "--truth-obstacles", ",".join(hazards)]


def _episode_to_json(ep):
    def conv(x):
        if isinstance(x, np.ndarray):
            return x.tolist()
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        if isinstance(x, list):
            return [conv(v) for v in x]
        return x
    return conv(ep)


def load_episode(path):
    with open(path) as f:
        ep = json.load(f)
    for k in ("demo", "robot"):
        if k in ep:
            ep[k] = {n: np.asarray(v) for n, v in ep[k].items()}
    return ep


def main(argv=None):
    ap = argparse.ArgumentParser(prog="semsafe-plan", description="demonstration + instruction → plan files")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--episode", help="a saved episode JSON (objects + demo tracks)")
    src.add_argument("--family", choices=tasks.FAMILIES, help="generate a demonstration of this family")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--instruction", help="override the episode's instruction")
    ap.add_argument("--weights", default=DEFAULT_WEIGHTS)
    ap.add_argument("--no-graph", action="store_true", help="the no-graph ablation planner")
    ap.add_argument("--oracle", action="store_true", help="ground-truth family/roles/arms (for testing the rest)")
    ap.add_argument("--save-episode", help="also write the episode JSON here")
    ap.add_argument("--out", required=True, help="output folder")
    a = ap.parse_args(argv)
    try:
        ep = load_episode(a.episode) if a.episode else tasks.make_episode(a.family, a.seed)
        if a.save_episode:
            with open(a.save_episode, "w") as f:
                json.dump(_episode_to_json(ep), f)
        pred = None if a.oracle else Predictor(a.weights, a.no_graph)
        g, xml, plan, scene = make_plan(ep, pred, a.instruction, a.oracle)
        write_plan(a.out, g, xml, plan, scene)
        if pred is not None:  # for the C++ planner: semsafe-vla-graph-plan graph.json --video video_feature.json
            with open(os.path.join(a.out, "video_feature.json"), "w") as f:
                json.dump(pred.last_video, f)
    except (OSError, ValueError, KeyError) as e:
        print(f"semsafe-plan: error: {e}", file=sys.stderr)
        return 1
    print(f"semsafe-plan: {plan['family']}, {len(plan['phases'])} phases, assignment {plan['assignment']['learned']}"
          f" (exact search: {plan['assignment']['exact_search']}) → {a.out}")
    return 0 if plan["tree_ok"] else 3


if __name__ == "__main__":
    sys.exit(main())
