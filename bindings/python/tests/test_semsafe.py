"""The Python binding, mirroring tests/capi: version check, bad input → Error with status and
message, struct layouts against the library, the closed loop through the binding, handles."""
import ctypes
import math
import os
import pathlib

import numpy as np
import pytest

import semsafe
from semsafe import _capi

MODELS = pathlib.Path(semsafe.models_dir())
HOME = np.array([0.0, -1.6, 1.6, -1.6, -1.6, 0.0] * 2)
BOX = np.array([[x, y, z] for x in (0.4, 0.7) for y in (0.25, 0.45) for z in (0.0, 0.03)])


@pytest.fixture(scope="module")
def cell():
    with semsafe.Cell.load(MODELS / "cells/dual_ur.json") as c:
        yield c


def test_version_matches_header():
    assert semsafe.version() == _capi.HEADER_VERSION_NUMBER == semsafe.VERSION_NUMBER
    assert semsafe.abi_version() == _capi.HEADER_ABI_VERSION
    assert semsafe.__version__.count(".") == 2
    assert semsafe.status_string(_capi.ERR_PARSE).startswith("SEMSAFE_ERR_PARSE")


def test_struct_layouts_match_the_header():
    # the C library rejects struct_size below its layout: the ctypes mirror must be the full size
    s = _capi.FilterSettings()
    semsafe._lib.semsafe_filter_settings_default(ctypes.byref(s))
    assert s.struct_size == ctypes.sizeof(_capi.FilterSettings)
    for T, fn in [(_capi.Environment, "semsafe_environment_default"), (_capi.Nominal, "semsafe_nominal_default"),
                  (_capi.SimSettings, "semsafe_sim_settings_default"), (_capi.UrdfOptions, "semsafe_urdf_options_default")]:
        x = T()
        getattr(semsafe._lib, fn)(ctypes.byref(x))
        assert x.struct_size == ctypes.sizeof(T), T.__name__
    assert ctypes.sizeof(_capi.TaskTarget) == 8 + 8 * (3 + 9 + 4 + 3 + 3)
    assert ctypes.sizeof(_capi.Diagnostics) == 192
    assert ctypes.sizeof(_capi.StalePolicy) == 8 * 10
    for T, fn in [(_capi.SceneSettings, "semsafe_scene_settings_default"), (_capi.SceneDesc, "semsafe_scene_desc_default"),
                  (_capi.StalePolicy, "semsafe_stale_policy_default"), (_capi.SafetyLimits, "semsafe_safety_limits_default")]:
        x = T()
        getattr(semsafe._lib, fn)(ctypes.byref(x))
        assert x.struct_size == ctypes.sizeof(T), T.__name__
    assert ctypes.sizeof(_capi.SceneObject) == 8 * (2 + 1 + 3 + 9 + 3 + 2 + 3 + 1)
    assert ctypes.sizeof(_capi.Rule) == 16 + 8 + 32 and ctypes.sizeof(_capi.Grasp) == 8 + 96


def test_loading_errors():
    with pytest.raises(semsafe.Error) as e:
        semsafe.Model.load_json("/nonexistent/robot.json")
    assert e.value.status == _capi.ERR_IO and "/nonexistent/robot.json" in e.value.message
    with pytest.raises(semsafe.Error) as e:
        semsafe.Cell.load("/nonexistent/cell.json")
    assert e.value.status_name == "ERR_IO"
    with pytest.raises(semsafe.Error) as e:
        semsafe.Model.from_urdf_string("<robot name='x'><link name=")
    assert e.value.status == _capi.ERR_PARSE and e.value.message
    with pytest.raises(semsafe.Error) as e:
        semsafe.Model.load_json(MODELS / "robots/ur5e.urdf")
    assert e.value.status == _capi.ERR_PARSE
    with pytest.raises(semsafe.Error) as e:
        semsafe.Model.load_urdf(MODELS / "robots/ur5e.urdf", acceleration_limit=math.inf)
    assert e.value.status == _capi.ERR_NOT_FINITE


def test_models_and_single_robot_cell():
    with semsafe.Model.load_json(MODELS / "robots/ur5e.json") as m:
        assert m.dof == 6 and m.name
    xml = (MODELS / "robots/ur10e.urdf").read_text()
    with semsafe.Model.from_urdf_string(xml) as m, semsafe.Cell.from_model(m, table_height=-0.5) as c:
        assert c.dof == 6 and c.arm_count == 1
        with semsafe.Filter(c, "velocity") as f:
            u = f.step(HOME[:6], np.zeros(6))
            assert u.shape == (6,) and np.all(np.isfinite(u))
    m.close()  # closing twice is harmless
    with pytest.raises(semsafe.Error) as e:
        _ = m.dof
    assert e.value.status == _capi.ERR_WRONG_STATE


def test_cell_accessors(cell):
    assert cell.dof == 12 and cell.arm_count == 2
    assert cell.arm(1) == ("ur10e", 6, 6)
    with pytest.raises(semsafe.Error):
        cell.arm(2)
    lim = cell.joint_limits()
    assert np.all(lim["position_min"] < lim["position_max"]) and np.all(lim["torque_max"] > 0)


def test_filter_creation_errors(cell):
    with pytest.raises(semsafe.Error) as e:
        semsafe.Filter(cell, "acceleration")
    assert e.value.status == _capi.ERR_INVALID_ARGUMENT
    with pytest.raises(semsafe.Error) as e:
        semsafe.Filter(cell, "torque", settings={"period_s": -1.0})
    assert e.value.status == _capi.ERR_INVALID_ARGUMENT
    with pytest.raises(semsafe.Error) as e:
        semsafe.Filter(cell, "torque", settings={"period_s": math.nan})
    assert e.value.status == _capi.ERR_NOT_FINITE
    with pytest.raises(semsafe.Error):
        semsafe.Filter(cell, "torque", settings={"no_such_setting": 1})
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    with pytest.raises(semsafe.Error) as e:
        semsafe.Filter(cell, "torque", obstacles={"laptop": BOX, "sheet": flat})
    assert e.value.status == _capi.ERR_INVALID_ARGUMENT and "sheet" in e.value.message
    with pytest.raises(semsafe.Error) as e:
        semsafe.Filter(cell, "torque", settings={"max_obstacles": 1}, obstacles=[BOX, BOX + 0.1])
    assert e.value.status == _capi.ERR_CAPACITY
    with pytest.raises(semsafe.Error) as e:
        semsafe.Filter(cell, "torque", obstacles=[BOX * math.nan])
    assert e.value.status == _capi.ERR_NOT_FINITE
    with pytest.raises(semsafe.Error) as e:
        semsafe.Filter(cell, "torque", moving=[((0.5, 0, 0.5), -0.1, (0, 0, 0))])
    assert e.value.status == _capi.ERR_INVALID_ARGUMENT


def test_step_bad_input_brakes(cell):
    with semsafe.Filter(cell, "torque", obstacles=[BOX]) as f:
        qd = np.zeros(12)
        f.step(HOME, qd)
        out = np.full(12, -1.0)
        bad = HOME.copy()
        bad[3] = math.nan
        with pytest.raises(semsafe.Error) as e:
            f.step(bad, qd, out=out)
        assert e.value.status == _capi.ERR_NOT_FINITE and "q[3]" in e.value.message
        # the braking command at rest: the arm held against gravity (semsafe_filter_gravity at HOME)
        assert np.allclose(out, f.gravity(HOME), rtol=1e-9, atol=1e-9)
        assert f.diagnostics()["braking"] and f.diagnostics()["consecutive_rejections"] == 1
        bad[3] = 100.0
        with pytest.raises(semsafe.Error) as e:
            f.step(bad, qd)
        assert e.value.status == _capi.ERR_INVALID_ARGUMENT and "outside its range" in e.value.message
        with pytest.raises(semsafe.Error) as e:
            f.step(HOME[:11], qd)
        assert e.value.status == _capi.ERR_SIZE_MISMATCH
        with pytest.raises(semsafe.Error) as e:
            f.step(HOME, qd, joint_command=np.full(12, math.inf))
        assert e.value.status == _capi.ERR_NOT_FINITE
        with pytest.raises(semsafe.Error) as e:
            f.step(HOME, qd, targets=[None])
        assert e.value.status == _capi.ERR_SIZE_MISMATCH
        with pytest.raises(semsafe.Error) as e:
            f.step(HOME, qd, targets=[((0.4, 0.2, 0.4), 2 * np.eye(3)), None])
        assert e.value.status == _capi.ERR_INVALID_ARGUMENT
        with pytest.raises(semsafe.Error) as e:
            f.step(HOME, qd, targets=[((0.4, 0.2, 0.4), (0, 0, 0, 0)), None])
        assert e.value.status == _capi.ERR_INVALID_ARGUMENT
        with pytest.raises(semsafe.Error) as e:
            f.step(HOME, qd, posture=HOME[:3])
        assert e.value.status == _capi.ERR_SIZE_MISMATCH
        d = f.diagnostics()  # sizes are checked in Python first; the last C-side rejection was the quaternion
        assert d["step_status"] == _capi.ERR_INVALID_ARGUMENT and d["outcome"] == "fallback"
        assert d["steps"] == 1 and d["rejected_steps"] == 5
        f.reset_protective_stop()  # not latched (6 < 25): a no-op
        u = f.step(HOME, qd, targets=[((0.4, 0.2, 0.4), (1, 0, 0, 0)), None])
        assert np.all(np.isfinite(u)) and f.diagnostics()["step_status"] == 0


def test_protective_stop_after_1000_nan_states(cell):
    """A sensor failing for 2 s mid-motion (torque level, the simulator driven by what comes back):
    every rejection brakes within the torque limits, the 25th latches the protective stop, the arm
    stops and is held (dead reckoning on the model), a good state then raises ERR_PROTECTIVE_STOP
    with the braking command, reset resumes with every barrier non-negative."""
    tmax = cell.joint_limits()["torque_max"]
    nan = np.full(12, math.nan)
    with semsafe.Filter(cell, "torque") as f, semsafe.Simulator(cell) as sim:
        sim.set_state(HOME)
        p0, r0 = sim.tcp_pose(0)
        p1, r1 = sim.tcp_pose(1)
        targets = [(p0 + np.array([0, 0.3, 0]), r0), (p1 - np.array([0, 0.3, 0]), r1)]
        u = np.empty(12)
        for _ in range(150):
            q, qd = sim.state()
            f.step(q, qd, targets=targets, out=u)
            sim.set_command(u)
            sim.step()
        speed = float(np.max(np.abs(sim.state()[1])))
        start, _ = sim.tcp_pose(0)
        latched_at = None
        for k in range(1000):
            with pytest.raises(semsafe.Error) as e:
                f.step(nan, nan, targets=targets, out=u)
            assert e.value.status == _capi.ERR_NOT_FINITE
            assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= tmax + 1e-9)
            d = f.diagnostics()
            assert d["braking"] and d["consecutive_rejections"] == k + 1
            if d["protective_stop"] and latched_at is None:
                latched_at = k + 1
            sim.set_command(u)
            sim.step()
        assert latched_at == 25
        q, qd = sim.state()
        end, _ = sim.tcp_pose(0)
        assert speed > 0.2 and np.max(np.abs(qd)) < 1e-3 and np.linalg.norm(end - start) < 0.05
        with pytest.raises(semsafe.Error) as e:
            f.step(q, qd, targets=targets, out=u)
        assert e.value.status == _capi.ERR_PROTECTIVE_STOP and "protective stop" in e.value.message
        f.reset_protective_stop()
        f.step(q, qd, targets=targets, out=u)
        d = f.diagnostics()
        assert not d["protective_stop"] and d["consecutive_rejections"] == 0
        assert min(d["h_min"].values()) >= -1e-6


def test_diagnostics_and_rows(cell):
    with semsafe.Filter(cell, "torque", obstacles={"laptop": BOX}) as f:
        with pytest.raises(semsafe.Error) as e:
            f.nominal_command()
        assert e.value.status == _capi.ERR_WRONG_STATE
        f.step(HOME, np.zeros(12))
        d = f.diagnostics()
        assert d["rows"] >= 100
        assert d["h_min"]["C_self"] > 0 and d["h_min"]["C_env"] > 0 and math.isinf(d["h_min"]["C_sem"])
        rows = f.rows()
        assert len(rows) == d["rows"] and all(n.startswith("C_") for n, _, _ in rows)
        assert any("laptop" in n for n, _, _ in rows)
        assert f.nominal_command().shape == (12,)


def test_safe_joint_command_passes_unchanged(cell):
    with semsafe.Filter(cell, "velocity") as f:
        u = np.zeros(12)
        u[0], u[7] = 0.01, -0.01
        out = f.step(HOME, np.zeros(12), joint_command=u)
        assert f.diagnostics()["outcome"] == "nominal"
        np.testing.assert_allclose(out, u, atol=1e-12)


def test_simulator_errors(cell):
    with pytest.raises(semsafe.Error):
        semsafe.Simulator(cell, actuation="magic")
    with pytest.raises(semsafe.Error) as e:
        semsafe.Simulator(cell, max_substep_s=0.01)
    assert e.value.status == _capi.ERR_INVALID_ARGUMENT
    with semsafe.Simulator(cell) as sim:
        q = HOME.copy()
        q[0] = 50.0
        with pytest.raises(semsafe.Error) as e:
            sim.set_state(q)
        assert e.value.status == _capi.ERR_INVALID_ARGUMENT and "q[0]" in e.value.message
        with pytest.raises(semsafe.Error) as e:
            sim.set_command(np.full(12, math.nan))
        assert e.value.status == _capi.ERR_NOT_FINITE
        with pytest.raises(semsafe.Error):
            sim.step(-1.0)
        sim.set_state(HOME)
        sim.step()
        assert abs(sim.time - 0.002) < 1e-12
        p, R = sim.tcp_pose(1)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        with pytest.raises(semsafe.Error):
            sim.tcp_pose(2)


def test_closed_loop_keeps_barriers(cell):
    """Torque filter on the simulator, each TCP driven into the other arm (as tests/capi)."""
    with semsafe.Filter(cell, "torque") as f, semsafe.Simulator(cell, hard_stops=False) as sim:
        sim.set_state(HOME)
        p0, R0 = sim.tcp_pose(0)
        p1, R1 = sim.tcp_pose(1)
        targets = [(p1, R0), (p0, R1)]
        min_h = {c: math.inf for c in semsafe.CATEGORIES}
        modified = 0
        u = np.empty(12)
        for _ in range(1000):
            q, qd = sim.state()
            f.step(q, qd, targets=targets, out=u)
            d = f.diagnostics()
            for c, h in d["h_min"].items():
                min_h[c] = min(min_h[c], h)
            modified += d["outcome"] != "nominal"
            sim.set_command(u)
            sim.step()
        assert min_h["C_lim"] >= -1e-6 and min_h["C_self"] >= -1e-6 and min_h["C_env"] >= -1e-6
        assert min_h["C_self"] < 0.05
        assert modified > 100


# --- scene API (mirrors test_scene_bad_input / test_scene_closed_loop / test_runtime_settings of
# tests/capi/capi_c_test.c) -----------------------------------------------------------------------

SCENE_JSON = (MODELS / "scenes/table4_electronics.json").read_text()
RULES_JSON = (MODELS / "scenes/rules_example.json").read_text()
CUP = np.array([[x, y, z] for x in (-0.045, 0.045) for y in (-0.045, 0.045) for z in (-0.075, 0.075)])


def plain_scene():
    objects = [{"id": "laptop", "attributes": ["electronic"], "position": (0.6, 0.3, 0.01), "box": (0.33, 0.23, 0.02)},
               {"id": "cup", "label": "cup of water", "attributes": ["liquid", "container"], "vertices": CUP,
                "mass_kg": 0.3}]
    grasps = [{"arm": 0, "object": 1, "position": (0, 0, 0.1)}]
    rules = [{"kind": "not_above", "subject": "held_object", "arm": 0, "object": 0, "margin_m": 0.05}]
    return objects, grasps, rules


def expect_error(status, fn, *args, contains=None, **kw):
    with pytest.raises(semsafe.Error) as e:
        fn(*args, **kw)
    assert e.value.status == status, e.value
    if contains is not None:
        assert contains in e.value.message, e.value.message
    return e.value


def test_scene_json_bad_input(cell):
    assert semsafe._lib.semsafe_capabilities() & (1 << 4)
    expect_error(_capi.ERR_INVALID_ARGUMENT, semsafe.Scene, cell, max_objects=0)
    expect_error(_capi.ERR_NOT_FINITE, semsafe.Scene, cell, max_age_s=math.nan)
    with semsafe.Scene(cell, max_objects=4) as s, semsafe.Scene(cell, max_objects=3) as small:
        expect_error(_capi.ERR_PARSE, s.set_json, '{"format": "semsafe.scene/1", "objects": [')
        expect_error(_capi.ERR_NOT_FINITE, s.set_json, SCENE_JSON, None, math.nan)
        expect_error(_capi.ERR_CAPACITY, small.set_json, SCENE_JSON)
        expect_error(_capi.ERR_PARSE, s.set_json, SCENE_JSON.replace('"electronic"', '"electrick"', 1),
                     contains="$.objects[0].attributes")
        expect_error(_capi.ERR_PARSE, s.set_json, SCENE_JSON, RULES_JSON.replace('"keep_upright"', '"keep_upwrong"'))
        expect_error(_capi.ERR_PARSE, s.set_json, SCENE_JSON, RULES_JSON.replace('"phone"', '"phony"'))
        assert s.published_count == 0 and s.rule_names() == []
        s.set_json(SCENE_JSON, RULES_JSON)
        assert s.published_count == 1
        names = s.rule_names()
        for want in ("not_above(ur5e.held_object, laptop)", "keep_upright(ur5e.held_object)", "speed_near(ur10e.tool, phone)"):
            assert names.count(want) == 1, names
        expect_error(_capi.ERR_INVALID_ARGUMENT, s.set_max_age, 0.0)


def test_scene_plain_bad_input(cell):
    with semsafe.Scene(cell, max_objects=4) as s:
        def bad(status, mutate, contains=None):
            objects, grasps, rules = plain_scene()
            mutate(objects, grasps, rules)
            expect_error(status, s.set, objects, grasps, rules, contains=contains)
        bad(_capi.ERR_NULL_ARGUMENT, lambda o, g, r: o[0].update(id=None), "objects[0].id")
        bad(_capi.ERR_NOT_FINITE, lambda o, g, r: o[0].update(position=(0.6, math.nan, 0.0)), "objects[0].position")
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: o[0].update(rotation=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: o[0].update(box=(0.3, 0.2, -1)))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: o[0].update(attributes=1 << 20))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: o[1].update(up_axis=(0, 0, 0)))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: o[1].update(id="laptop"))
        bad(_capi.ERR_CAPACITY, lambda o, g, r: o.extend({"id": n} for n in "abc"), "max_objects")
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: g[0].update(object=9))
        bad(_capi.ERR_NOT_FINITE, lambda o, g, r: g[0].update(position=(math.inf, 0, 0)))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(kind=9), "rules[0].kind")
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(subject=5))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(subject="links", links=1 << 40))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(arm=2))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(margin_m=3.0))
        bad(_capi.ERR_NOT_FINITE, lambda o, g, r: r[0].update(margin_m=math.nan))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(object=2))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(kind="keep_upright", subject="tool", max_tilt_rad=0.3))
        bad(_capi.ERR_INVALID_ARGUMENT, lambda o, g, r: r[0].update(kind="speed_near", radius_m=0.0))
        expect_error(_capi.ERR_INVALID_ARGUMENT, s.set, [{"id": "x", "attributes": ["electrick"]}])
        assert s.published_count == 0
        s.set(*plain_scene())
        assert s.published_count == 1
    with semsafe.Scene(cell, max_rules=1, builtin_rules=False) as one:
        objects, grasps, rules = plain_scene()
        rules.append({"kind": "keep_out", "subject": "tool", "arm": 1, "object": 0, "margin_m": 0.05})
        expect_error(_capi.ERR_CAPACITY, one.set, objects, grasps, rules, contains="max_rules")
        one.set(objects, grasps, rules[:1])
        assert one.rule_names() == ["not_above(ur5e.held_object, laptop)"]


def test_scene_attach(cell):
    with semsafe.Scene(cell) as s, semsafe.Filter(cell, "velocity") as f1, semsafe.Filter(cell, "velocity") as f2:
        s.set(*plain_scene())
        expect_error(_capi.ERR_INVALID_ARGUMENT, f1.attach_scene, s, speed_scale=0.0)
        expect_error(_capi.ERR_NOT_FINITE, f1.attach_scene, s, speed_scale=math.nan)
        expect_error(_capi.ERR_INVALID_ARGUMENT, f1.attach_scene, s, extra_margin_m=-0.1)
        f1.attach_scene(s)
        expect_error(_capi.ERR_WRONG_STATE, f2.attach_scene, s, contains="another filter")
        with semsafe.Model.load_json(MODELS / "robots/ur5e.json") as m, semsafe.Cell.from_model(m) as single, \
                semsafe.Scene(single) as other:
            expect_error(_capi.ERR_INVALID_ARGUMENT, f2.attach_scene, other)
        f1.attach_scene(None)
        f2.attach_scene(s)
        f2.step(HOME, np.zeros(12))
        d = f2.diagnostics()
        assert d["scene_attached"] and d["scene_sequence"] == 1 and not d["scene_stale"] and d["semantic_rows"] > 0
        assert math.isfinite(d["h_min"]["C_sem"])
        f2.attach_scene(None)
        f2.step(HOME, np.zeros(12))
        d = f2.diagnostics()
        assert not d["scene_attached"] and d["semantic_rows"] == 0 and math.isinf(d["h_min"]["C_sem"])


def cup_loop(cell, scene, steps=1500):
    """The UR5e's nominal carries the held cup to 0.2 m above the laptop; returns how deep the cup's
    centre (from the simulator's TCP pose, independent of the filter) got into the laptop's
    footprint inflated by the rule's 5 cm margin, and the smallest C_sem barrier value."""
    lo = np.array([0.6 - 0.165 - 0.05, 0.3 - 0.115 - 0.05])
    hi = np.array([0.6 + 0.165 + 0.05, 0.3 + 0.115 + 0.05])
    deepest, min_h = -1e9, math.inf
    with semsafe.Filter(cell, "velocity") as f, semsafe.Simulator(cell, actuation="velocity") as sim:
        if scene is not None:
            f.attach_scene(scene)
        q0 = HOME.copy()
        q0[0] = math.pi - 0.15  # the UR5e faces +x: the cup starts 6 cm outside the inflated footprint
        sim.set_state(q0)
        _, r0 = sim.tcp_pose(0)
        p1, r1 = sim.tcp_pose(1)
        targets = [((0.6, 0.3, 0.2), r0), (p1, r1)]
        u = np.empty(12)
        for _ in range(steps):
            q, qd = sim.state()
            f.step(q, qd, targets=targets, out=u)
            min_h = min(min_h, f.diagnostics()["h_min"]["C_sem"])
            sim.set_command(u)
            sim.step()
            p, r = sim.tcp_pose(0)
            c = (p + r @ np.array([0, 0, 0.1]))[:2]
            deepest = max(deepest, float(np.min(np.concatenate([c - lo, hi - c]))))
    return deepest, min_h


def test_scene_keeps_the_cup_off_the_laptop(cell):
    with semsafe.Scene(cell, builtin_rules=False, max_age_s=1e6) as s:
        s.set(*plain_scene())
        free, _ = cup_loop(cell, None)
        kept, min_h = cup_loop(cell, s)
    assert free > 0.05, free   # without the scene the cup goes over the laptop
    assert kept < 0.0, kept    # with it, the cup's centre stays out of the inflated footprint
    assert -1e-6 <= min_h < 0.05


def test_scene_staleness(cell):
    with semsafe.Scene(cell) as s, semsafe.Filter(cell, "velocity") as f:
        s.set(*plain_scene())
        f.attach_scene(s)
        f.step(HOME, np.zeros(12))
        assert not f.diagnostics()["scene_stale"]
        s.set_max_age(1e-3)
        t0 = semsafe.steady_time_s()
        while semsafe.steady_time_s() - t0 < 5e-3:
            pass
        f.step(HOME, np.zeros(12))
        d = f.diagnostics()
        assert d["scene_stale"] and d["scene_age_s"] >= 5e-3
        s.set_max_age(10.0)
        s.set(*plain_scene(), stamp_s=semsafe.steady_time_s())
        f.step(HOME, np.zeros(12))
        d = f.diagnostics()
        assert not d["scene_stale"] and d["scene_sequence"] == 2


def limits_loop(cell, a, b, reduced, steps=600):
    """UR5e nominal 0.36 m away (fast); filter a and b (scenes a / b attached) see the same states.
    Returns max |u_a - u_b| and the largest TCP velocity component measured on the simulator."""
    diff, axis = 0.0, 0.0
    with semsafe.Filter(cell, "velocity") as fa, semsafe.Filter(cell, "velocity") as fb, \
            semsafe.Simulator(cell, actuation="velocity") as sim:
        if a is not None:
            fa.attach_scene(a)
            fb.attach_scene(b)
        fa.set_reduced_mode(reduced)
        fb.set_reduced_mode(reduced)
        sim.set_state(HOME)
        p0, r0 = sim.tcp_pose(0)
        p1, r1 = sim.tcp_pose(1)
        targets = [(p0 + np.array([0.0, 0.35, 0.1]), r0), (p1, r1)]
        prev = p0
        for _ in range(steps):
            q, qd = sim.state()
            ua = fa.step(q, qd, targets=targets).copy()
            ub = fb.step(q, qd, targets=targets).copy()
            diff = max(diff, float(np.max(np.abs(ua - ub))))
            sim.set_command(ua)
            sim.step()
            p, _ = sim.tcp_pose(0)
            axis = max(axis, float(np.max(np.abs(p - prev))) / 0.002)
            prev = p
    return diff, axis


def test_scene_safety_limits_plain_equals_json(cell):
    """Mirrors test_scene_safety_limits in capi_c_test.c: the plain-struct limits and the same
    "safety_limits" JSON (peer) give identical commands; the speed box |v_i| <= v/sqrt(3) holds on
    the simulator and binds; trigger planes switch to the reduced set; bad fields are errors."""
    empty = '{"format": "semsafe.scene/1", "arms": ["ur5e", "ur10e"], "objects": []}'
    rules = ('{"format": "semsafe.rules/1", "rules": [], "safety_limits": {"normal": {"tcp_speed_mps": 0.25}, '
             '"reduced": {"tcp_speed_mps": 0.1}}}')
    lim = {"normal": {"tcp_speed_mps": 0.25}, "reduced": {"tcp_speed_mps": 0.1}}
    with semsafe.Scene(cell, builtin_rules=False, max_age_s=1e6) as a, \
            semsafe.Scene(cell, builtin_rules=False, max_age_s=1e6) as b:
        a.set([], safety_limits=lim)
        b.set_json(empty, rules)
        _, ax_free = limits_loop(cell, None, None, False)
        for reduced, v in ((False, 0.25), (True, 0.1)):
            diff, ax = limits_loop(cell, a, b, reduced)
            assert diff == 0.0
            assert ax <= v / math.sqrt(3) * 1.02, (reduced, ax)
            assert ax > v / math.sqrt(3) * 0.95, (reduced, ax)
        assert ax_free > 0.25 / math.sqrt(3) * 1.5
        with semsafe.Filter(cell, "velocity") as f:
            f.attach_scene(a)
            for offset, expect in ((-20.0, True), (20.0, False)):
                a.set([], safety_limits=dict(lim, triggers=[{"normal": (0, 0, 2), "offset": offset, "arms": [0], "name": "z"}]))
                f.step(HOME, np.zeros(12))
                assert f.diagnostics()["reduced_mode"] is expect
                assert f.diagnostics()["semantic_rows_dropped"] == 0
        n = a.published_count
        bad = [({"normal": {"tcp_speed_mps": float("nan")}}, _capi.ERR_NOT_FINITE),
               ({"normal": {"tcp_speed_mps": 0.0}}, _capi.ERR_INVALID_ARGUMENT),
               ({"reduced": {"momentum_kgmps": 2000.0}}, _capi.ERR_INVALID_ARGUMENT),
               ({"triggers": [{"normal": (0, 0, 0), "offset": 0.0}]}, _capi.ERR_INVALID_ARGUMENT),
               ({"triggers": [{"normal": (1, 0, 0), "offset": 0.0, "arms": [3]}]}, _capi.ERR_INVALID_ARGUMENT),
               ({"triggers": [{"normal": (1, 0, 0), "offset": 0.0}] * 9}, _capi.ERR_CAPACITY)]
        for spec, status in bad:
            with pytest.raises(semsafe.Error) as e:
                a.set([], safety_limits=spec)
            assert e.value.status == status, (spec, e.value)
            assert "safety_limits" in str(e.value)
        with pytest.raises(semsafe.Error):
            a.set([], safety_limits={"normal": {"tcp_speed": 1.0}})  # misspelt key: the binding refuses it
        assert a.published_count == n


@pytest.mark.parametrize("level", ["torque", "velocity"])
def test_held_object_stays_above_the_table(cell, level):
    """The UR5e holds the cup of plain_scene() (9 x 9 x 15 cm box, centre 10 cm beyond the TCP along
    the tool axis) and its nominal goes to 1.5 cm above the table. Independent check: the cup's
    lowest corner from the simulator's TCP pose and the grasp. With the scene the filter lets it
    touch the table (held objects are grasped from and placed onto it; 2 mm contact allowance) but
    not go into it; without the scene (the peer) the cup goes 9-14 cm into the table."""
    objects, grasps, _ = plain_scene()
    corners = np.asarray(CUP, dtype=float).reshape(-1, 3) + np.array([0.0, 0.0, 0.1])

    def run(with_scene):
        lowest = math.inf
        with semsafe.Filter(cell, level) as f, semsafe.Simulator(cell, actuation=level) as sim, \
                semsafe.Scene(cell, max_age_s=1e6, builtin_rules=False) as s:
            if with_scene:
                s.set(objects, grasps)
                f.attach_scene(s)
            sim.set_state(HOME)
            p0, r0 = sim.tcp_pose(0)
            p1, r1 = sim.tcp_pose(1)
            targets = [((0.35, 0.45, 0.015), r0), (p1, r1)]
            u = np.empty(12)
            for _ in range(1500):
                q, qd = sim.state()
                f.step(q, qd, targets=targets, out=u)
                sim.set_command(u)
                sim.step()
                p, r = sim.tcp_pose(0)
                lowest = min(lowest, float(np.min((p + corners @ r.T)[:, 2])))
        return lowest

    free, kept = run(False), run(True)
    print(f"{level}: lowest cup corner without the scene {free:+.4f} m, with it {kept:+.4f} m")
    assert free < 0.0, free                     # the nominal really pushes the cup into the table
    assert -0.002 - 1e-4 <= kept < 0.01, (level, kept)  # down to the table (the target asks for more), not into it


def test_runtime_settings_reduced_mode_and_gravity(cell):
    with semsafe.Filter(cell, "velocity") as f, semsafe.Simulator(cell) as sim:
        sim.set_state(HOME)
        p0, r0 = sim.tcp_pose(0)
        p1, r1 = sim.tcp_pose(1)
        targets = [(p0 + [0, 0, 0.02], r0), (p1, r1)]
        f.step(HOME, np.zeros(12), targets=targets, posture=HOME)
        u4 = f.nominal_command()
        kp = f.settings()["kp_vel_task"]
        f.update_settings(kp_vel_task=2 * kp)
        f.step(HOME, np.zeros(12), targets=targets, posture=HOME)
        u8 = f.nominal_command()
        assert np.abs(u4).max() > 1e-3
        np.testing.assert_allclose(u8, 2 * u4, rtol=0, atol=1e-9)
        expect_error(_capi.ERR_INVALID_ARGUMENT, f.update_settings, max_rows=100, contains="max_rows")
        expect_error(_capi.ERR_NOT_FINITE, f.update_settings, period_s=math.nan)
        assert f.settings()["kp_vel_task"] == 2 * kp
        with semsafe.Scene(cell) as s:
            s.set_json(SCENE_JSON, RULES_JSON)
            f.attach_scene(s)
            f.step(HOME, np.zeros(12))
            assert not f.diagnostics()["reduced_mode"]
            f.set_reduced_mode(True)
            f.step(HOME, np.zeros(12))
            assert f.diagnostics()["reduced_mode"]
            f.set_reduced_mode(False)
            f.step(HOME, np.zeros(12))
            assert not f.diagnostics()["reduced_mode"]
            f.attach_scene(None)
        # gravity compensation: Γ = g(q) holds the simulated cell still, Γ = 0 lets it fall
        drift = []
        for compensate in (True, False):
            with semsafe.Simulator(cell, hard_stops=False) as s2:
                s2.set_state(HOME)
                for _ in range(50):
                    q, _ = s2.state()
                    s2.set_command(f.gravity(q) if compensate else np.zeros(12))
                    s2.step()
                drift.append(float(np.abs(s2.state()[0] - HOME).max()))
        assert drift[0] < 1e-6 and drift[1] > 1e-2, drift
        expect_error(_capi.ERR_SIZE_MISMATCH, f.gravity, HOME[:6])
        expect_error(_capi.ERR_NOT_FINITE, f.gravity, np.full(12, math.nan))
