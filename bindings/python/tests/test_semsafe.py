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
    assert ctypes.sizeof(_capi.Diagnostics) == 112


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


def test_step_bad_input_keeps_the_last_safe_command(cell):
    with semsafe.Filter(cell, "torque", obstacles=[BOX]) as f:
        qd = np.zeros(12)
        safe = f.step(HOME, qd).copy()
        out = np.full(12, -1.0)
        bad = HOME.copy()
        bad[3] = math.nan
        with pytest.raises(semsafe.Error) as e:
            f.step(bad, qd, out=out)
        assert e.value.status == _capi.ERR_NOT_FINITE and "q[3]" in e.value.message
        assert np.array_equal(out, safe)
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
        u = f.step(HOME, qd, targets=[((0.4, 0.2, 0.4), (1, 0, 0, 0)), None])
        assert np.all(np.isfinite(u)) and f.diagnostics()["step_status"] == 0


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
