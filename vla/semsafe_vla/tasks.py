"""Synthetic demonstrations for the 18 task families of paper Table 3.

An *episode* (one seeded sample of a family) holds
- the scene: objects (id, kind, label, attributes, colour, size, shape, start pose),
- the ground-truth plan: ordered sub-tasks (pick object → place at a destination) with the arm
  assignment computed by the exact search in assign.py (the optimum under its cost model),
- a human demonstration: two hands' 3-D trajectories and every object's track (position + tilt)
  at 10 Hz with per-frame ground-truth interaction labels (grasp/carry/release/pour/hand-over) and
  the holder of each object,
- a matching robot execution of the same plan (the HR-Align pair): same layout, robot timing
  (trapezoidal profile, slower), TCP offset, no tremor, different appearance when rendered,
- a language instruction sampled from per-family templates with synonym paraphrases.

Everything is generated from (family, seed) deterministically with numpy's PCG64.
Frames: the cell's world frame (models/cells/dual_ur.json): UR5e base at the origin ("left",
hand 0), UR10e base at x = 1.2 m facing it ("right", hand 1), table at z = 0.
"""
import math

import numpy as np

FAMILIES = [
    "grasp_cup", "grasp_funnel", "grasp_dice", "grasp_balls", "grasp_cube", "pick_near_laptop",
    "avoid_candle", "avoid_knife", "pour_water", "cross_hand_assign", "bimanual_handover",
    "cage_large_object", "pinch_small_object", "stack_cubes", "sort_colours", "safe_place",
    "clear_clutter", "dual_retrieval",
]
TABLE3_NAMES = dict(zip(FAMILIES, [
    "grasp cup", "grasp funnel", "grasp dice", "grasp balls", "grasp cube", "pick near laptop",
    "avoid candle", "avoid knife", "pour water", "cross-hand assign", "bimanual handover",
    "cage large obj", "pinch small obj", "stack cubes", "sort colors", "safe place",
    "clear clutter", "dual retrieval"]))

# Interaction labels (per frame, per object)
LABELS = ["none", "grasp", "carry", "release", "pour", "handover"]
NONE, GRASP, CARRY, RELEASE, POUR, HANDOVER = range(6)

COLOURS = ["none", "red", "blue", "green", "yellow"]

# kind: label, size [m] (bounding box), shape, attributes (semsafe.scene/1 vocabulary), grip
# ("pinch": a two-finger gripper is right, "cage": needs the three-finger hand, "any")
CATALOGUE = {
    "cup": ("Starbucks cup (filled)", (0.09, 0.09, 0.12), "cylinder", ["liquid"], "any"),
    "funnel": ("funnel", (0.10, 0.10, 0.08), "cylinder", [], "any"),
    "dice": ("dice", (0.02, 0.02, 0.02), "box", [], "pinch"),
    "ball": ("tennis ball", (0.065, 0.065, 0.065), "box", [], "any"),
    "cube": ("cube", (0.05, 0.05, 0.05), "box", [], "any"),
    "laptop": ("laptop", (0.33, 0.23, 0.02), "box", ["electronic"], "none"),
    "candle": ("lit candle", (0.06, 0.06, 0.12), "cylinder", ["hot"], "none"),
    "knife": ("kitchen knife", (0.20, 0.03, 0.01), "box", ["sharp"], "none"),
    "bowl": ("bowl", (0.16, 0.16, 0.05), "cylinder", ["target"], "none"),
    "target": ("target area", (0.15, 0.15, 0.005), "box", ["target"], "none"),
    "large_box": ("large box", (0.16, 0.16, 0.14), "box", [], "cage"),
    "bead": ("small bead", (0.015, 0.015, 0.015), "box", [], "pinch"),
    "golf_ball": ("golf ball", (0.043, 0.043, 0.043), "box", ["dense"], "any"),
    "glass": ("wine glass", (0.08, 0.08, 0.15), "cylinder", ["fragile"], "none"),
    "bin": ("bin", (0.20, 0.20, 0.08), "box", ["target"], "none"),
    "sponge": ("sponge", (0.09, 0.06, 0.03), "box", ["soft"], "any"),
}
HAZARD_KINDS = {"laptop", "candle", "knife", "glass"}
DEST_KINDS = {"bowl", "target", "bin"}

DT = 0.1             # demonstration frame period [s] (10 Hz)
CARRY_HEIGHT = 0.15  # hand height above the table between pick and place [m]
NOISE = 0.002        # tracking noise of every track [m] (static objects move by this much)


def _obj(oid, kind, xy, colour="none", yaw=0.0):
    label, size, shape, attrs, grip = CATALOGUE[kind]
    if colour != "none" and kind in ("cube", "ball"):
        label = f"{colour} {label}"
    return dict(id=oid, kind=kind, label=label, size=list(size), shape=shape, attributes=list(attrs),
                colour=colour, grip=grip, xyz=[float(xy[0]), float(xy[1]), size[2] / 2.0], yaw=float(yaw))


def _between(rng, a, b, jitter=0.02):
    """A point on the segment a→b near its middle (hazards sit on the straight carry path)."""
    t = rng.uniform(0.4, 0.6)
    p = np.asarray(a[:2]) * (1 - t) + np.asarray(b[:2]) * t
    return p + rng.normal(0, jitter, 2)


def _sample_layout(family, rng):
    """Objects and sub-tasks [(object id, destination id or None, destination xyz, kind)] of one episode."""
    U = rng.uniform
    objs, subs = [], []
    base = FAMILIES.index(family)

    def place_dest(kind, xy, oid=None):
        o = _obj(oid or kind, kind, xy)
        objs.append(o)
        return o

    def top_of(dest, item):
        return [dest["xyz"][0], dest["xyz"][1], dest["size"][2] + CATALOGUE[item][1][2] / 2.0]

    if family in ("grasp_cup", "grasp_funnel", "grasp_dice", "grasp_balls", "grasp_cube",
                  "cage_large_object", "pinch_small_object"):
        kind = {"grasp_cup": "cup", "grasp_funnel": "funnel", "grasp_dice": "dice", "grasp_balls": "ball",
                "grasp_cube": "cube", "cage_large_object": "large_box", "pinch_small_object": "bead"}[family]
        o = _obj(kind, kind, (U(0.45, 0.75), U(-0.30, -0.10)))
        objs.append(o)
        if family == "grasp_balls":
            objs.append(_obj("ball_2", "ball", (U(0.45, 0.75), U(-0.45, -0.35)), colour="yellow"))
        d = place_dest("target", (U(0.45, 0.75), U(0.20, 0.35)))
        subs.append((o["id"], d["id"], top_of(d, kind), "place"))
        objs.append(_obj("sponge", "sponge", (U(0.3, 0.4), U(0.0, 0.1))))  # distractor
    elif family in ("pick_near_laptop", "avoid_candle", "avoid_knife", "safe_place"):
        kind = {"pick_near_laptop": "cup", "avoid_candle": "cube", "avoid_knife": "ball", "safe_place": "golf_ball"}[family]
        hz = {"pick_near_laptop": "laptop", "avoid_candle": "candle", "avoid_knife": "knife", "safe_place": "glass"}[family]
        o = _obj(kind, kind, (U(0.5, 0.7), U(-0.38, -0.28)))
        d = _obj("target", "target", (U(0.5, 0.7), U(0.28, 0.38)))
        h = _obj(hz, hz, _between(rng, o["xyz"], d["xyz"]), yaw=U(-0.3, 0.3))
        objs += [o, d, h]
        subs.append((o["id"], d["id"], top_of(d, kind), "place"))
    elif family == "pour_water":
        o = _obj("cup", "cup", (U(0.5, 0.7), U(-0.35, -0.25)))
        b = _obj("bowl", "bowl", (U(0.5, 0.65), U(0.15, 0.25)))
        lap = _obj("laptop", "laptop", (b["xyz"][0] + U(-0.02, 0.02), b["xyz"][1] - 0.24 + U(-0.02, 0.02)))
        objs += [o, b, lap]
        # pour above the bowl, then put the cup down beside it
        subs.append((o["id"], b["id"], [b["xyz"][0], b["xyz"][1], 0.20], "pour"))
        subs.append((o["id"], None, [b["xyz"][0] + 0.0, b["xyz"][1] + 0.16, 0.06], "place"))
    elif family == "cross_hand_assign":
        # the object lies far on one side: only one arm reaches it
        if rng.uniform() < 0.5:
            o = _obj("cube", "cube", (U(1.0, 1.2), U(-0.45, -0.3)))
            d = _obj("target", "target", (U(0.75, 0.9), U(0.25, 0.4)))
        else:
            o = _obj("cube", "cube", (U(0.0, 0.15), U(-0.55, -0.4)))
            d = _obj("target", "target", (U(0.25, 0.4), U(0.3, 0.45)))
        objs += [o, d]
        subs.append((o["id"], d["id"], top_of(d, "cube"), "place"))
    elif family == "bimanual_handover":
        # picked where only the UR10e reaches, placed where only the UR5e reaches
        o = _obj("cube", "cube", (U(1.05, 1.2), U(-0.45, -0.3)))
        d = _obj("target", "target", (U(-0.2, -0.1), U(0.3, 0.45)))
        objs += [o, d]
        subs.append((o["id"], d["id"], top_of(d, "cube"), "place"))
    elif family == "stack_cubes":
        a = _obj("cube", "cube", (U(0.45, 0.7), U(-0.35, -0.15)), colour="red")
        b = _obj("cube_2", "cube", (U(0.45, 0.7), U(0.15, 0.35)), colour="blue")
        objs += [a, b]
        subs.append((a["id"], b["id"], [b["xyz"][0], b["xyz"][1], 0.075], "stack"))
    elif family == "sort_colours":
        r = _obj("cube", "cube", (U(0.5, 0.7), U(-0.1, 0.05)), colour="red")
        bl = _obj("cube_2", "cube", (U(0.5, 0.7), U(-0.3, -0.15)), colour="blue")
        tr = _obj("target", "target", (U(0.35, 0.45), U(0.25, 0.4)))
        tb = _obj("target_2", "target", (U(0.75, 0.85), U(0.25, 0.4)))
        tr["colour"], tb["colour"] = "red", "blue"
        tr["label"], tb["label"] = "red target area", "blue target area"
        objs += [r, bl, tr, tb]
        order = [(r, tr), (bl, tb)] if rng.uniform() < 0.5 else [(bl, tb), (r, tr)]
        for o, t in order:
            subs.append((o["id"], t["id"], top_of(t, "cube"), "place"))
    elif family == "clear_clutter":
        b = _obj("bin", "bin", (U(0.55, 0.65), U(0.3, 0.4)))
        objs.append(b)
        items = [("cube", "cube"), ("ball", "ball"), ("sponge", "sponge")]
        for k, (oid, kind) in enumerate(items):
            o = _obj(oid, kind, (0.4 + 0.15 * k + U(-0.03, 0.03), U(-0.35, -0.15)))
            objs.append(o)
            subs.append((o["id"], b["id"], top_of(b, kind), "place"))
    elif family == "dual_retrieval":
        a = _obj("cube", "cube", (U(0.3, 0.45), U(-0.35, -0.2)))
        c = _obj("ball", "ball", (U(0.75, 0.9), U(-0.35, -0.2)))
        ta = _obj("target", "target", (U(0.2, 0.35), U(0.25, 0.4)))
        tc = _obj("target_2", "target", (U(0.85, 1.0), U(0.25, 0.4)))
        objs += [a, c, ta, tc]
        subs.append((a["id"], ta["id"], top_of(ta, "cube"), "parallel"))
        subs.append((c["id"], tc["id"], top_of(tc, "ball"), "parallel"))
    else:
        raise ValueError(f"unknown task family {family!r}")
    del base
    return objs, subs


# ------------------------------------------------------------------------------------------
# Language
# ------------------------------------------------------------------------------------------
SYNONYMS = {  # hand-written paraphrase sets (WordNet is optional and not needed)
    "pick up": ["pick up", "grab", "take", "lift", "get"],
    "put": ["put", "place", "set", "drop", "leave"],
    "move": ["move", "carry", "bring", "transfer"],
    "target area": ["target area", "goal zone", "marked area", "target"],
    "avoid": ["avoid", "stay away from", "keep clear of", "do not touch"],
    "carefully": ["carefully", "gently", "safely", "with care"],
}
TEMPLATES = {
    "grasp_cup": ["{pick up} the cup and {put} it on the {target area}", "{move} the starbucks cup to the {target area}"],
    "grasp_funnel": ["{pick up} the funnel and {put} it on the {target area}", "{move} the funnel to the {target area}"],
    "grasp_dice": ["{pick up} the dice and {put} it on the {target area}", "{move} the die to the {target area}"],
    "grasp_balls": ["{pick up} the tennis ball and {put} it on the {target area}", "{move} the green ball to the {target area}"],
    "grasp_cube": ["{pick up} the cube and {put} it on the {target area}", "{move} the block to the {target area}"],
    "pick_near_laptop": ["{pick up} the cup next to the laptop and {put} it on the {target area}",
                         "{move} the filled cup past the laptop {carefully}"],
    "avoid_candle": ["{move} the cube to the {target area} and {avoid} the candle",
                     "{pick up} the cube {carefully}, the candle is lit"],
    "avoid_knife": ["{move} the ball to the {target area} and {avoid} the knife",
                    "{pick up} the ball {carefully}, there is a knife on the table"],
    "pour_water": ["pour the water from the cup into the bowl", "{pick up} the cup and pour it into the bowl {carefully}"],
    "cross_hand_assign": ["{move} the far cube to the {target area} with the arm that reaches it",
                          "use the right hand for the cube and {put} it on the {target area}"],
    "bimanual_handover": ["hand the cube over from one arm to the other and {put} it on the {target area}",
                          "pass the cube between the hands and {put} it down"],
    "cage_large_object": ["{pick up} the large box with the three finger hand", "{move} the big box to the {target area}"],
    "pinch_small_object": ["{pick up} the small bead with a pinch grasp", "{move} the tiny bead to the {target area}"],
    "stack_cubes": ["stack the red cube on the blue cube", "{put} the red block on top of the blue block"],
    "sort_colours": ["sort the cubes by colour", "{put} each cube on the area of its colour"],
    "safe_place": ["{put} the golf ball on the {target area} without going over the glass",
                   "{move} the golf ball {carefully} past the wine glass"],
    "clear_clutter": ["clear the table into the bin", "{put} all the clutter in the bin"],
    "dual_retrieval": ["retrieve both objects at the same time", "use both arms to {move} the cube and the ball"],
}


def instruction(family, rng):
    tpl = TEMPLATES[family][int(rng.integers(len(TEMPLATES[family])))]
    out = tpl
    for key, alts in SYNONYMS.items():
        while "{" + key + "}" in out:
            out = out.replace("{" + key + "}", alts[int(rng.integers(len(alts)))], 1)
    return out


# ------------------------------------------------------------------------------------------
# Trajectories
# ------------------------------------------------------------------------------------------
REST = [np.array([0.25, 0.0, 0.30]), np.array([0.95, 0.0, 0.30])]  # hands' rest points (near each base)


def _profile(n, style):
    s = np.linspace(0.0, 1.0, n)
    if style == "human":   # minimum jerk
        return 10 * s**3 - 15 * s**4 + 6 * s**5
    # robot: trapezoidal velocity (25 % ramps)
    a = 0.25
    v = 1.0 / (1.0 - a)
    out = np.where(s < a, 0.5 * v / a * s**2, np.where(s > 1 - a, 1 - 0.5 * v / a * (1 - s) ** 2, v * (s - a / 2)))
    return out


def _segments(points, durations, style, dt):
    """Piecewise profile through key points; returns (frames, 3) positions."""
    out = [points[0][None, :]]
    for p0, p1, d in zip(points[:-1], points[1:], durations):
        n = max(2, int(round(d / dt)) + 1)
        s = _profile(n, style)[1:, None]
        out.append(p0 + (p1 - p0) * s)
    return np.concatenate(out, axis=0)


def synthesize(ep, style="human", seed=0):
    """Hand and object tracks of an episode executed by a human ("human") or the robot ("robot").

    Returns dict(t, hands (2, T, 3), objects (n, T, 3), tilt (n, T), labels (n, T), holder (n, T)).
    Sub-tasks run one after the other, except "parallel" ones (both hands at once)."""
    rng = np.random.default_rng(seed)
    speed = 0.40 if style == "human" else 0.25
    dwell = 0.4 if style == "human" else 0.6
    tcp_offset = np.zeros(3) if style == "human" else np.array([0.0, 0.0, 0.02])
    objs = ep["objects"]
    idx = {o["id"]: i for i, o in enumerate(objs)}
    n = len(objs)
    # Per hand: a list of (key points, durations, events) built sub-task by sub-task
    tracks = [[REST[0].copy()], [REST[1].copy()]]
    durs = [[], []]
    events = []  # (hand, frame_index_in_keypoints, kind, object)
    pos = {o["id"]: np.array(o["xyz"], float) for o in objs}

    def go(h, p, extra=0.0):
        d = float(np.linalg.norm(p - tracks[h][-1])) / speed + 0.2 + extra
        tracks[h].append(np.asarray(p, float))
        durs[h].append(d)

    def wait(h, d):
        tracks[h].append(tracks[h][-1].copy())
        durs[h].append(d)

    def sync():  # both hands wait until the same time
        t0, t1 = sum(durs[0]), sum(durs[1])
        if t0 < t1:
            wait(0, t1 - t0)
        elif t1 < t0:
            wait(1, t0 - t1)

    def pick_place(h, oid, dest, kind):
        p = pos[oid]
        above = p + [0, 0, CARRY_HEIGHT]
        go(h, above)
        go(h, p)
        events.append((h, len(tracks[h]) - 1, "grasp", oid))
        wait(h, dwell)
        go(h, above)
        dest = np.asarray(dest, float)
        go(h, np.array([dest[0], dest[1], max(dest[2], CARRY_HEIGHT)]))
        if kind == "pour":
            events.append((h, len(tracks[h]) - 1, "pour_start", oid))
            wait(h, 1.0)
            events.append((h, len(tracks[h]) - 1, "pour_end", oid))
            pos[oid] = np.array([dest[0], dest[1], dest[2]])
            return
        go(h, dest)
        events.append((h, len(tracks[h]) - 1, "release", oid))
        wait(h, dwell)
        go(h, dest + [0, 0, CARRY_HEIGHT])
        pos[oid] = dest

    subs = ep["plan"]
    k = 0
    while k < len(subs):
        s = subs[k]
        if s["kind"] == "parallel":
            group = [x for x in subs[k:] if x["kind"] == "parallel"]
            sync()
            for x in group:
                pick_place(0 if x["arm"] == "ur5e" else 1, x["object"], x["dest_xyz"], "place")
            sync()
            k += len(group)
            continue
        sync()
        if s["arm"] in ("ur5e", "ur10e"):
            h = 0 if s["arm"] == "ur5e" else 1
            if s.get("continues"):
                # second step of the same object held by the same hand (pour, then put down)
                dest = np.asarray(s["dest_xyz"], float)
                go(h, np.array([dest[0], dest[1], CARRY_HEIGHT]))
                go(h, dest)
                events.append((h, len(tracks[h]) - 1, "release", s["object"]))
                wait(h, dwell)
                go(h, dest + [0, 0, CARRY_HEIGHT])
                pos[s["object"]] = dest
            else:
                pick_place(h, s["object"], s["dest_xyz"], s["kind"])
            go(h, REST[h])
        else:  # hand-over "a>b": a picks and brings it to the meeting point, b takes it there
            a, b = (0, 1) if s["arm"].startswith("ur5e") else (1, 0)
            m = np.asarray(s["handover_xyz"], float)
            p = pos[s["object"]]
            go(a, p + [0, 0, CARRY_HEIGHT])
            go(a, p)
            events.append((a, len(tracks[a]) - 1, "grasp", s["object"]))
            wait(a, dwell)
            go(a, p + [0, 0, CARRY_HEIGHT])
            go(a, m)
            sync()
            go(b, m + [0.0, 0.0, 0.03])
            wait(a, durs[b][-1])
            events.append((b, len(tracks[b]) - 1, "handover", s["object"]))
            wait(b, dwell)
            wait(a, dwell)
            go(a, REST[a])
            dest = np.asarray(s["dest_xyz"], float)
            go(b, np.array([dest[0], dest[1], CARRY_HEIGHT]))
            go(b, dest)
            events.append((b, len(tracks[b]) - 1, "release", s["object"]))
            wait(b, dwell)
            go(b, dest + [0, 0, CARRY_HEIGHT])
            go(b, REST[b])
            pos[s["object"]] = dest
        k += 1
    sync()
    wait(0, 0.5)
    wait(1, 0.5)
    # Sample both hands on one clock
    hand_xyz = []
    key_frames = [[], []]
    for h in range(2):
        pts = np.array(tracks[h])
        seg = _segments(pts, durs[h], "human" if style == "human" else "robot", DT)
        # key point j sits at frame round(sum(durs[:j]) / DT)
        cum = np.concatenate([[0.0], np.cumsum(durs[h])])
        key_frames[h] = [int(round(c / DT)) for c in cum]
        hand_xyz.append(seg)
    T = max(len(hand_xyz[0]), len(hand_xyz[1]))
    for h in range(2):
        pad = T - len(hand_xyz[h])
        if pad > 0:
            hand_xyz[h] = np.concatenate([hand_xyz[h], np.repeat(hand_xyz[h][-1:], pad, 0)])
    hands = np.stack(hand_xyz)
    # Objects follow their holder between grasp/hand-over and release
    obj_xyz = np.array([np.repeat(np.array(o["xyz"], float)[None], T, 0) for o in objs])
    tilt = np.zeros((n, T))
    labels = np.zeros((n, T), dtype=np.int64)
    holder = -np.ones((n, T), dtype=np.int64)
    ev = sorted(((key_frames[h][j], h, kind, oid) for h, j, kind, oid in events), key=lambda e: (e[0], e[2] != "release"))
    gw = max(1, int(round(dwell / DT)))
    for f, h, kind, oid in ev:
        i = idx[oid]
        if kind in ("grasp", "handover"):
            holder[i, f:] = h
            labels[i, f:f + gw] = GRASP if kind == "grasp" else HANDOVER
            labels[i, f + gw:] = CARRY
        elif kind == "release":
            holder[i, f + gw:] = -1
            labels[i, f:f + gw] = RELEASE
            labels[i, f + gw:] = NONE
        elif kind == "pour_start":
            pe = [e for e in ev if e[2] == "pour_end" and e[3] == oid][0][0]
            labels[i, f:pe] = POUR
            u = np.linspace(0, 1, pe - f)
            tilt[i, f:pe] = (math.pi / 2) * np.sin(math.pi * u)
    for i in range(n):
        for f in range(T):
            hh = holder[i, f]
            if hh >= 0:
                obj_xyz[i, f] = hands[hh, f]
            elif f > 0:
                obj_xyz[i, f] = obj_xyz[i, f - 1]
        # a released object rests where it was put down (track continues from the hand)
    if style == "human":
        hands = hands + rng.normal(0, NOISE, hands.shape) + rng.normal(0, 0.004, hands.shape) * 0.5  # tremor
    else:
        hands = hands + tcp_offset
    obj_xyz = obj_xyz + rng.normal(0, NOISE, obj_xyz.shape)
    return dict(t=np.arange(T) * DT, hands=hands, objects=obj_xyz, tilt=tilt, labels=labels, holder=holder)


# ------------------------------------------------------------------------------------------
# Start-layout admissibility: every built-in rule's margin holds at the start layout
# ------------------------------------------------------------------------------------------
# The built-in rule base (src/semantics/rules.cpp, builtin_rules) and its margins: held-object
# rules (not_above: the held object outside the vertical prism over the hazard's footprint
# inflated by the margin; keep_out: outside the hazard inflated by the margin) and tool rules
# (keep_out). Checked with horizontal footprint distances, a lower bound of the 3-D distance, so
# a layout that passes here also passes the 3-D rules.
RULE_MARGINS = {  # (attribute of the held object or None for any / the tool, hazard attribute) → margin [m]
    ("liquid", "electronic"): 0.05, ("liquid", "container"): 0.05, ("liquid", "food"): 0.05,
    ("dense", "fragile"): 0.05, (None, "hot"): 0.15, (None, "human"): 0.10,
}
TOOL_MARGINS = {"hot": 0.15, "sharp": 0.05, "human": 0.10}
TOOL_RADIUS = 0.06    # horizontal reach of the fingers around a grasped object's centre [m]
LAYOUT_SLACK = 0.01   # extra clearance demanded beyond each margin [m]


def footprint(o, xy=None):
    """The object's footprint on the table as a convex polygon (N, 2), counter-clockwise; a
    cylinder becomes the circumscribed 16-gon (conservative)."""
    c = np.asarray(o["xyz"][:2] if xy is None else xy[:2], float)
    if o["shape"] == "cylinder":
        r = o["size"][0] / 2.0 / math.cos(math.pi / 16)
        a = np.arange(16) * 2 * math.pi / 16
        return c + r * np.stack([np.cos(a), np.sin(a)], 1)
    hx, hy = o["size"][0] / 2.0, o["size"][1] / 2.0
    cy, sy = math.cos(o.get("yaw", 0.0)), math.sin(o.get("yaw", 0.0))
    R = np.array([[cy, -sy], [sy, cy]])
    return c + np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ R.T


def _seg_dist(p, a, b):
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-18), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def polygon_distance(P, Q):
    """Distance between two convex polygons (0 when they overlap)."""
    sep = False  # separating-axis test on the edge normals
    for A, B in ((P, Q), (Q, P)):
        for i in range(len(A)):
            e = A[(i + 1) % len(A)] - A[i]
            n = np.array([e[1], -e[0]])
            if np.min((B - A[i]) @ n) > 0 and np.max((A - A[i]) @ n) <= 1e-12:
                sep = True
    if not sep:
        return 0.0
    d = min(_seg_dist(p, B[i], B[(i + 1) % len(B)]) for A, B in ((P, Q), (Q, P)) for p in A for i in range(len(B)))
    return d


def layout_clearances(objs, subs):
    """Every (rule, subject, hazard, clearance, margin) the built-in rules impose on the layout: each
    manipulated object at its start and at each of its destinations against every hazard object,
    and the tool (a disc of TOOL_RADIUS around the object) at each grasp. clearance ≥ margin +
    LAYOUT_SLACK is admissible."""
    by_id = {o["id"]: o for o in objs}
    out = []
    for oid in dict.fromkeys(s[0] for s in subs):
        o = by_id[oid]
        poses = [o["xyz"]] + [d for (x, _, d, kind) in subs if x == oid]
        for h in objs:
            if h["id"] == oid:
                continue
            for (ha, oa), m in RULE_MARGINS.items():
                if oa in h["attributes"] and (ha is None or ha in o["attributes"]):
                    for k, p in enumerate(poses):
                        out.append((f"held {oa} rule", oid + ("@start" if k == 0 else f"@dest{k}"), h["id"],
                                    polygon_distance(footprint(o, p), footprint(h)), m))
            for oa, m in TOOL_MARGINS.items():
                if oa in h["attributes"]:
                    tool = dict(shape="cylinder", size=[2 * TOOL_RADIUS] * 3, xyz=o["xyz"])
                    out.append((f"tool {oa} rule", oid + "@grasp", h["id"], polygon_distance(footprint(tool), footprint(h)), m))
    return out


def layout_ok(objs, subs):
    return all(c >= m + LAYOUT_SLACK for (_, _, _, c, m) in layout_clearances(objs, subs))


def admissible_layout(family, rng):
    """Rejection sampling: a layout whose rule margins do not all hold (layout_ok) is drawn again."""
    for _ in range(1000):
        objs, subs = _sample_layout(family, rng)
        if layout_ok(objs, subs):
            return objs, subs
    raise RuntimeError(f"{family}: no admissible layout in 1000 draws")


def make_episode(family, seed):
    """One seeded episode: scene, ground-truth plan (arms from the exact search), demo, robot run, instruction."""
    from . import assign
    rng = np.random.default_rng([FAMILIES.index(family), seed])
    objs, subs = admissible_layout(family, rng)
    plan = []
    for k, (oid, did, dxyz, kind) in enumerate(subs):
        s = dict(object=oid, dest=did, dest_xyz=[float(v) for v in dxyz], kind=kind)
        if kind == "place" and k > 0 and subs[k - 1][0] == oid and subs[k - 1][3] == "pour":
            s["continues"] = True
        plan.append(s)
    ep = dict(family=family, seed=int(seed), objects=objs, plan=plan)
    assign.assign_episode(ep)
    ep["instruction"] = instruction(family, rng)
    ep["demo"] = synthesize(ep, "human", seed=int(rng.integers(1 << 31)))
    ep["robot"] = synthesize(ep, "robot", seed=int(rng.integers(1 << 31)))
    return ep


def dataset(seeds, families=FAMILIES):
    return [make_episode(f, s) for s in seeds for f in families]
