"""semsafe — Python binding of the semsafe C ABI (capi/semsafe.h) through ctypes.

    import numpy as np, semsafe
    with semsafe.Cell.load(semsafe.models_dir() + "/cells/dual_ur.json") as cell, \\
         semsafe.Filter(cell, "torque", obstacles=[box_vertices]) as f:
        u = f.step(q, qd, targets=[(p0, R0), (p1, R1)])      # numpy in, numpy out
        d = f.diagnostics()                                  # dict: h_min, outcome, active rows, ...

Errors raise semsafe.Error (status code, status name, message). Handles close on `with` exit, on
close(), or when garbage-collected. The library is found through $SEMSAFE_LIBRARY, next to this
package, or the system loader; its version is checked against the header version this binding was
written for at import (same major version and ABI generation, library minor ≥ binding minor).

Threading: like the C handles, a Filter or Simulator must be used by one thread at a time; ctypes
releases the GIL during each C call. Real-time note: Filter.step allocates Python objects (numpy
arrays); for a hard real-time loop use the C ABI directly.
"""
import ctypes
import os
import pathlib
import weakref

import numpy as np

from . import _capi
from ._capi import CATEGORY_COUNT

_lib, library_path = _capi.load_library()
try:
    _capi.bind(_lib)
except AttributeError as e:  # a symbol missing: library older than the binding
    raise ImportError(f"semsafe: {library_path} lacks {e}; the library is older than this binding") from None


def _check_version():
    lib = _lib.semsafe_version()
    major, minor = lib // 10000, (lib // 100) % 100
    if major != _capi.HEADER_VERSION_MAJOR or minor < _capi.HEADER_VERSION_MINOR or \
            _lib.semsafe_abi_version() != _capi.HEADER_ABI_VERSION:
        raise ImportError(
            f"semsafe: library {library_path} is version {_lib.semsafe_version_string().decode()} "
            f"(ABI {_lib.semsafe_abi_version()}), this binding needs "
            f"{_capi.HEADER_VERSION_MAJOR}.{_capi.HEADER_VERSION_MINOR}.x (ABI {_capi.HEADER_ABI_VERSION})")


_check_version()

__version__ = _lib.semsafe_version_string().decode()
VERSION_NUMBER = _capi.HEADER_VERSION_NUMBER

CATEGORIES = ("C_lim", "C_self", "C_env", "C_sem")
OUTCOMES = ("nominal", "modified", "slack", "fallback")
_STATUS_NAMES = {v: k for k, v in vars(_capi).items() if k == "OK" or k.startswith("ERR_")}


def version():
    """Library version as MAJOR*10000 + MINOR*100 + PATCH."""
    return _lib.semsafe_version()


def abi_version():
    return _lib.semsafe_abi_version()


def status_string(status):
    return _lib.semsafe_status_string(int(status)).decode()


def models_dir():
    """The shipped models: $SEMSAFE_MODELS_DIR, or <prefix>/share/semsafe/models next to the library."""
    env = os.environ.get("SEMSAFE_MODELS_DIR")
    if env:
        return env
    lib = pathlib.Path(library_path).resolve()
    for base in (lib.parent.parent, lib.parent.parent.parent):
        cand = base / "share" / "semsafe" / "models"
        if cand.is_dir():
            return str(cand)
    raise Error(_capi.ERR_IO, "cannot find the shipped models; set SEMSAFE_MODELS_DIR")


class Error(Exception):
    """A failed semsafe call: .status (int), .status_name ("ERR_PARSE"), .message."""

    def __init__(self, status, message):
        self.status = int(status)
        self.status_name = _STATUS_NAMES.get(self.status, "ERR_UNKNOWN")
        self.message = message
        super().__init__(f"{self.status_name}: {message}" if message else status_string(status))


def _raise(status, message=""):
    if status != _capi.OK:
        raise Error(status, message)


_ERR_LEN = 1024


def _errbuf():
    return ctypes.create_string_buffer(_ERR_LEN)


def _vec(x, n, name):
    a = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
    if a.size != n:
        raise Error(_capi.ERR_SIZE_MISMATCH, f"{name} has {a.size} elements, expected {n}")
    return a


def _dp(a):
    return a.ctypes.data_as(_capi.DP)


class _Handle:
    _destroy = None

    def __init__(self, handle):
        self._h = ctypes.c_void_p(handle)
        self._finalizer = weakref.finalize(self, type(self)._destroy, handle)

    @property
    def handle(self):
        if not self._h:
            raise Error(_capi.ERR_WRONG_STATE, f"{type(self).__name__} is closed")
        return self._h

    def close(self):
        self._finalizer()
        self._h = ctypes.c_void_p()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _urdf_options(acceleration_limit, armature, base_link):
    o = _capi.UrdfOptions()
    _lib.semsafe_urdf_options_default(ctypes.byref(o))
    if acceleration_limit is not None:
        o.acceleration_limit = acceleration_limit
    if armature is not None:
        o.armature = armature
    keep = base_link.encode() if base_link else None
    o.base_link = keep
    return o, keep


class Model(_Handle):
    """One robot (immutable)."""
    _destroy = _lib.semsafe_model_destroy

    @classmethod
    def _load(cls, fn, *args):
        out, err = ctypes.c_void_p(), _errbuf()
        _raise(fn(*args, ctypes.byref(out), err, _ERR_LEN), err.value.decode(errors="replace"))
        return cls(out.value)

    @classmethod
    def load_json(cls, path):
        """A semsafe robot JSON file (DH or tree)."""
        return cls._load(_lib.semsafe_model_load_json_file, os.fsencode(path))

    @classmethod
    def load_urdf(cls, path, acceleration_limit=None, armature=None, base_link=None):
        o, _keep = _urdf_options(acceleration_limit, armature, base_link)
        return cls._load(_lib.semsafe_model_load_urdf_file, os.fsencode(path), ctypes.byref(o))

    @classmethod
    def from_urdf_string(cls, xml, acceleration_limit=None, armature=None, base_link=None):
        o, _keep = _urdf_options(acceleration_limit, armature, base_link)
        return cls._load(_lib.semsafe_model_load_urdf_string, xml.encode(), ctypes.byref(o))

    @property
    def dof(self):
        n = ctypes.c_size_t()
        _raise(_lib.semsafe_model_dof(self.handle, ctypes.byref(n)))
        return n.value

    @property
    def name(self):
        return _lib.semsafe_model_name(self.handle).decode()


class Cell(_Handle):
    """Robots placed in a work cell (immutable)."""
    _destroy = _lib.semsafe_cell_destroy

    @classmethod
    def load(cls, path):
        out, err = ctypes.c_void_p(), _errbuf()
        _raise(_lib.semsafe_cell_load_file(os.fsencode(path), ctypes.byref(out), err, _ERR_LEN),
               err.value.decode(errors="replace"))
        return cls(out.value)

    @classmethod
    def from_model(cls, model, table_height=0.0):
        out, err = ctypes.c_void_p(), _errbuf()
        _raise(_lib.semsafe_cell_from_model(model.handle, float(table_height), ctypes.byref(out), err, _ERR_LEN),
               err.value.decode(errors="replace"))
        return cls(out.value)

    @property
    def dof(self):
        n = ctypes.c_size_t()
        _raise(_lib.semsafe_cell_dof(self.handle, ctypes.byref(n)))
        return n.value

    @property
    def arm_count(self):
        n = ctypes.c_size_t()
        _raise(_lib.semsafe_cell_arm_count(self.handle, ctypes.byref(n)))
        return n.value

    def arm(self, i):
        """(name, dof, offset) of arm i."""
        d, o = ctypes.c_size_t(), ctypes.c_size_t()
        _raise(_lib.semsafe_cell_arm_info(self.handle, i, ctypes.byref(d), ctypes.byref(o)), f"arm {i} out of range")
        return _lib.semsafe_cell_arm_name(self.handle, i).decode(), d.value, o.value

    def joint_limits(self):
        """dict of stacked arrays: position_min, position_max, velocity_max, torque_max."""
        n = self.dof
        out = {k: np.empty(n) for k in ("position_min", "position_max", "velocity_max", "torque_max")}
        _raise(_lib.semsafe_cell_joint_limits(self.handle, *(_dp(v) for v in out.values()), n))
        return out


def filter_settings(**overrides):
    """A semsafe_filter_settings_t with the defaults, overridden by keyword (e.g. margin_self_m=0.05);
    class_k may be a list of CATEGORY_COUNT (gamma, gamma1, gamma2) triples."""
    s = _capi.FilterSettings()
    _lib.semsafe_filter_settings_default(ctypes.byref(s))
    for k, v in overrides.items():
        if k == "class_k":
            for i, (g, g1, g2) in enumerate(v):
                s.class_k[i] = _capi.ClassK(g, g1, g2)
        elif k in dict(_capi.FilterSettings._fields_) and k != "struct_size":
            setattr(s, k, v)
        else:
            raise Error(_capi.ERR_INVALID_ARGUMENT, f"unknown filter setting '{k}'")
    return s


class _EnvStorage:
    """Keeps the arrays an Environment points to alive during the C call."""

    def __init__(self, table=True, workspace=None, obstacles=(), moving=()):
        self.env = _capi.Environment()
        _lib.semsafe_environment_default(ctypes.byref(self.env))
        self.env.table = 1 if table else 0
        if workspace is not None:
            lo, hi = workspace
            self.env.workspace_enabled = 1
            self.env.workspace_min[:] = [float(x) for x in lo]
            self.env.workspace_max[:] = [float(x) for x in hi]
        self.arrays, self.names = [], []
        obs = list(obstacles.items()) if isinstance(obstacles, dict) else [(None, o) for o in obstacles]
        self.obs = (_capi.Obstacle * max(1, len(obs)))()
        for i, (name, verts) in enumerate(obs):
            v = np.ascontiguousarray(verts, dtype=np.float64)
            if v.ndim != 2 or v.shape[1] != 3:
                raise Error(_capi.ERR_SIZE_MISMATCH, f"obstacle {i}: vertices must be an (N, 3) array, got {v.shape}")
            self.arrays.append(v)
            nm = name.encode() if name else None
            self.names.append(nm)
            self.obs[i] = _capi.Obstacle(_dp(v), v.shape[0], nm)
        self.env.obstacles = self.obs
        self.env.obstacle_count = len(obs)
        mov = list(moving)
        self.mov = (_capi.MovingSphere * max(1, len(mov)))()
        for i, m in enumerate(mov):
            if isinstance(m, dict):
                c, r, vel, name = m["center"], m["radius"], m.get("velocity", (0, 0, 0)), m.get("name")
            else:
                c, r, vel = m[:3]
                name = m[3] if len(m) > 3 else None
            nm = name.encode() if name else None
            self.names.append(nm)
            self.mov[i] = _capi.MovingSphere((ctypes.c_double * 3)(*map(float, c)), float(r),
                                              (ctypes.c_double * 3)(*map(float, vel)), nm)
        self.env.moving = self.mov
        self.env.moving_count = len(mov)


def _level(level):
    if level in ("velocity", 0):
        return 0
    if level in ("torque", 1):
        return 1
    raise Error(_capi.ERR_INVALID_ARGUMENT, f"level must be 'velocity' or 'torque', not {level!r}")


class Filter(_Handle):
    """The OSCBF safety filter of a cell at velocity or torque level.

    Filter(cell, level="torque", settings=None, table=True, workspace=None, obstacles=(), moving=())
      settings:  a filter_settings(...) struct or a dict of overrides;
      workspace: (min_xyz, max_xyz) keeps every TCP in the box;
      obstacles: list of (N, 3) vertex arrays, or {name: vertices}; convex hulls;
      moving:    list of (center, radius, velocity[, name]) spheres.
    """
    _destroy = _lib.semsafe_filter_destroy

    def __init__(self, cell, level="torque", settings=None, table=True, workspace=None, obstacles=(), moving=()):
        if settings is None:
            settings = filter_settings()
        elif isinstance(settings, dict):
            settings = filter_settings(**settings)
        env = _EnvStorage(table, workspace, obstacles, moving)
        out, err = ctypes.c_void_p(), _errbuf()
        _raise(_lib.semsafe_filter_create(cell.handle, _level(level), ctypes.byref(settings), ctypes.byref(env.env),
                                          ctypes.byref(out), err, _ERR_LEN), err.value.decode(errors="replace"))
        super().__init__(out.value)
        n = ctypes.c_size_t()
        _lib.semsafe_filter_dof(self._h, ctypes.byref(n))
        self.dof = n.value
        self.arm_count = cell.arm_count
        self.level = "torque" if _level(level) else "velocity"
        self._targets = (_capi.TaskTarget * self.arm_count)()
        self._nominal = _capi.Nominal()
        self._diag = _capi.Diagnostics()
        self._diag.struct_size = ctypes.sizeof(_capi.Diagnostics)

    def _error(self, status):
        raise Error(status, _lib.semsafe_filter_last_error(self._h).decode(errors="replace"))

    def set_environment(self, table=True, workspace=None, obstacles=(), moving=()):
        env = _EnvStorage(table, workspace, obstacles, moving)
        st = _lib.semsafe_filter_set_environment(self.handle, ctypes.byref(env.env))
        if st != _capi.OK:
            self._error(st)

    def step(self, q, qd, targets=None, joint_command=None, posture=None, out=None):
        """One control step; returns the filtered command (q̇ [rad/s] or Γ [N·m], length dof).

        targets: one entry per arm, each None (hold posture), (position, rotation) with rotation a
                 3×3 matrix or a quaternion (w, x, y, z), or a dict with position, rotation,
                 linear_velocity, angular_velocity;
        joint_command: the caller's nominal q̇ or Γ (instead of targets);
        posture: null-space posture (length dof); default the first q seen;
        out: optional float64 array of length dof to write into (returned).
        On a rejected input Error is raised; `out` (when given) then holds the braking command (never
        a replayed one). Enough consecutive rejections latch a protective stop: then every step raises
        Error(ERR_PROTECTIVE_STOP) with the braking command in `out` until reset_protective_stop().
        """
        n = self.dof
        qa, qda = _vec(q, n, "q"), _vec(qd, n, "qd")
        nom = self._nominal
        _lib.semsafe_nominal_default(ctypes.byref(nom))
        keep = []
        if joint_command is not None:
            if targets is not None:
                raise Error(_capi.ERR_INVALID_ARGUMENT, "give targets or joint_command, not both")
            jc = _vec(joint_command, n, "joint_command")
            keep.append(jc)
            nom.source = 1
            nom.joint_command = _dp(jc)
            nom.joint_command_size = n
        elif targets is not None:
            targets = list(targets)
            if len(targets) != self.arm_count:
                raise Error(_capi.ERR_SIZE_MISMATCH, f"{len(targets)} targets for {self.arm_count} arms")
            for i, t in enumerate(targets):
                self._fill_target(self._targets[i], t)
            nom.targets = self._targets
            nom.target_count = self.arm_count
        if posture is not None:
            pa = _vec(posture, n, "posture")
            keep.append(pa)
            nom.posture = _dp(pa)
            nom.posture_size = n
        if out is None:
            out = np.empty(n)
        elif not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.flags.c_contiguous and out.size == n):
            raise Error(_capi.ERR_SIZE_MISMATCH, f"out must be a contiguous float64 array of length {n}")
        st = _lib.semsafe_filter_step(self._h if self._h else self.handle, _dp(qa), _dp(qda), n, ctypes.byref(nom),
                                      _dp(out), n)
        if st != _capi.OK:
            self._error(st)
        return out

    @staticmethod
    def _fill_target(dst, t):
        ctypes.memset(ctypes.byref(dst), 0, ctypes.sizeof(dst))
        if t is None:
            return
        if isinstance(t, dict):
            pos, rot = t["position"], t.get("rotation", np.eye(3))
            lin, ang = t.get("linear_velocity", (0, 0, 0)), t.get("angular_velocity", (0, 0, 0))
        else:
            pos, rot = t
            lin = ang = (0, 0, 0)
        dst.active = 1
        dst.position[:] = [float(x) for x in np.asarray(pos, dtype=np.float64).reshape(3)]
        r = np.asarray(rot, dtype=np.float64)
        if r.size == 9:
            dst.rotation_kind = 0
            dst.rotation[:] = [float(x) for x in r.reshape(3, 3).reshape(-1)]  # row-major
        elif r.size == 4:
            dst.rotation_kind = 1
            dst.quaternion[:] = [float(x) for x in r.reshape(4)]
        else:
            raise Error(_capi.ERR_SIZE_MISMATCH, f"rotation must be 3×3 or a quaternion (w, x, y, z), got {r.shape}")
        dst.linear_velocity[:] = [float(x) for x in np.asarray(lin, dtype=np.float64).reshape(3)]
        dst.angular_velocity[:] = [float(x) for x in np.asarray(ang, dtype=np.float64).reshape(3)]

    def diagnostics(self):
        """Diagnostics of the last step as a dict (h_min keyed by category name)."""
        d = self._diag
        _raise(_lib.semsafe_filter_get_diagnostics(self.handle, ctypes.byref(d)))
        return {
            "step_status": d.step_status,
            "outcome": OUTCOMES[d.outcome] if 0 <= d.outcome < len(OUTCOMES) else d.outcome,
            "h_min": {CATEGORIES[c]: d.h_min[c] for c in range(CATEGORY_COUNT)},
            "rows": d.rows,
            "active_rows": d.active_rows,
            "active_row_names": self.active_row_names(d.active_rows),
            "slack_max": d.slack_max,
            "slack_sum": d.slack_sum,
            "qp_status": d.qp_status,
            "qp_iterations": d.qp_iterations,
            "compute_time_s": d.compute_time_s,
            "correction_norm": d.correction_norm,
            "steps": d.steps,
            "rejected_steps": d.rejected_steps,
            "scene_attached": bool(d.scene_attached),
            "scene_stale": bool(d.scene_stale),
            "scene_sequence": d.scene_sequence,
            "scene_age_s": d.scene_age_s,
            "semantic_rows": d.semantic_rows,
            "reduced_mode": bool(d.reduced_mode),
            "acceleration_relaxed": bool(d.acceleration_relaxed),
            "semantic_rows_dropped": d.semantic_rows_dropped,
            "plant_lagging": bool(d.plant_lagging),
            "tracking_error": d.tracking_error,
            "protective_stop": bool(d.protective_stop),
            "consecutive_rejections": d.consecutive_rejections,
            "braking": bool(d.braking),
            "budget_exhausted": bool(d.budget_exhausted),
            "budget_exhaustions": d.budget_exhaustions,
        }

    def reset_protective_stop(self):
        """Clears a latched protective stop and the rejection count; the next step filters again."""
        _raise(_lib.semsafe_filter_reset_protective_stop(self.handle))

    def settings(self):
        """The settings in force as a dict (field name → value; class_k as a list of triples)."""
        st = _capi.FilterSettings()
        st.struct_size = ctypes.sizeof(st)
        _raise(_lib.semsafe_filter_get_settings(self.handle, ctypes.byref(st)))
        out = {}
        for name, _ in _capi.FilterSettings._fields_:
            if name == "struct_size":
                continue
            v = getattr(st, name)
            out[name] = [(k.gamma, k.gamma1, k.gamma2) for k in v] if name == "class_k" else v
        return out

    def update_settings(self, **changes):
        """Changes tunables between steps (gains, margins, weights, period, ...); the capacities fixed
        at creation cannot change (Error ERR_INVALID_ARGUMENT). Nothing changes on failure."""
        st = filter_settings(**{**self.settings(), **changes})
        s2 = _lib.semsafe_filter_update_settings(self.handle, ctypes.byref(st))
        if s2 != _capi.OK:
            self._error(s2)

    def set_reduced_mode(self, reduced=True):
        """UR-style reduced mode for every arm (the attached scene's reduced limit set)."""
        _raise(_lib.semsafe_filter_set_reduced_mode(self.handle, 1 if reduced else 0))

    def gravity(self, q):
        """g(q) [N·m] (stacked, the tools included): the torque that holds the cell still at q."""
        qa = _vec(q, self.dof, "q")
        g = np.empty(self.dof)
        st = _lib.semsafe_filter_gravity(self.handle, _dp(qa), self.dof, _dp(g), self.dof)
        if st != _capi.OK:
            self._error(st)
        return g

    def attach_scene(self, scene, extra_margin_m=None, speed_scale=None, force_reduced_limits=None, **policy):
        """Feeds the C_sem rows from `scene` (a Scene of this cell; None detaches). While the scene is
        stale (or was never published) the policy applies: extra margin growing with the scene's age,
        scaled speeds, reduced limits, and the policy's own speed and momentum limits. Further keywords
        set the other fields of semsafe_stale_policy_t (tcp_speed_max_mps, elbow_speed_max_mps,
        momentum_max_kgmps, deceleration_mps2, object_speed_mps, margin_growth_max_m)."""
        pol = _capi.StalePolicy()
        _lib.semsafe_stale_policy_default(ctypes.byref(pol))
        if extra_margin_m is not None:
            pol.extra_margin_m = extra_margin_m
        if speed_scale is not None:
            pol.speed_scale = speed_scale
        if force_reduced_limits is not None:
            pol.force_reduced_limits = 1 if force_reduced_limits else 0
        known = {f[0] for f in _capi.StalePolicy._fields_} - {"struct_size", "extra_margin_m", "speed_scale", "force_reduced_limits"}
        for k, v in policy.items():
            if k not in known:
                raise TypeError(f"attach_scene: unknown stale policy field '{k}' (known: {', '.join(sorted(known))})")
            setattr(pol, k, float(v))
        st = _lib.semsafe_filter_attach_scene(self.handle, scene.handle if scene is not None else None, ctypes.byref(pol))
        if st != _capi.OK:
            self._error(st)
        self._scene = scene  # the scene must outlive the attachment

    def active_row_names(self, count=None):
        if count is None:
            _raise(_lib.semsafe_filter_get_diagnostics(self.handle, ctypes.byref(self._diag)))
            count = self._diag.active_rows
        names = []
        for k in range(count):
            s = _lib.semsafe_filter_active_row_name(self._h, k)
            if s is not None:
                names.append(s.decode())
        return names

    def rows(self):
        """List of (name, category, h) for every row of the last step."""
        d = self.diagnostics()
        out = []
        cat, h = ctypes.c_int(), ctypes.c_double()
        for r in range(d["rows"]):
            _raise(_lib.semsafe_filter_row_info(self._h, r, ctypes.byref(cat), ctypes.byref(h)))
            out.append((_lib.semsafe_filter_row_name(self._h, r).decode(), CATEGORIES[cat.value], h.value))
        return out

    def nominal_command(self):
        u = np.empty(self.dof)
        st = _lib.semsafe_filter_nominal_command(self.handle, _dp(u), self.dof)
        if st != _capi.OK:
            raise Error(st, "no accepted step yet" if st == _capi.ERR_WRONG_STATE else "")
        return u


def steady_time_s():
    """Seconds on the steady clock scene stamps use."""
    return _lib.semsafe_steady_time_s()


def _attribute_bits(attrs):
    if isinstance(attrs, int):
        return attrs
    bits = 0
    for a in attrs:
        if a not in _capi.ATTRIBUTES:
            raise Error(_capi.ERR_INVALID_ARGUMENT, f"unknown attribute '{a}' (one of {', '.join(_capi.ATTRIBUTES)})")
        bits |= 1 << _capi.ATTRIBUTES.index(a)
    return bits


def _rotation9(r, what):
    a = np.asarray(np.eye(3) if r is None else r, dtype=np.float64)
    if a.size != 9:
        raise Error(_capi.ERR_SIZE_MISMATCH, f"{what}: rotation must be 3×3")
    return [float(x) for x in a.reshape(-1)]


class Scene(_Handle):
    """The semantic scene of a cell and its rules, handed wait-free to one attached Filter.

    Scene(cell, max_objects=32, max_rules=128, max_age_s=0.5, builtin_rules=True)
      set_json(scene_json, rules_json=None, stamp_s=0)   "semsafe.scene/1" + "semsafe.rules/1" text
      set(objects, grasps=(), rules=(), stamp_s=0)       plain data, no text:
        objects: dicts {id, label?, attributes: ["liquid", ...], position, rotation (3×3)?,
                        box: (sx, sy, sz) | vertices: (N, 3), up_axis?, mass_kg?}
        grasps:  dicts {arm: index, object: index, position?, rotation?}   (tcp_T_object)
        rules:   dicts {kind: "keep_out"|"not_above"|"keep_upright"|"speed_near",
                        subject: "tool"|"links"|"held_object", arm, object?, links? (bit mask),
                        margin_m?, max_tilt_rad?, radius_m?, v_max_mps?}
    A rejected publication raises Error and leaves the current scene in place. One writer thread.
    """
    _destroy = _lib.semsafe_scene_destroy

    def __init__(self, cell, max_objects=None, max_rules=None, max_age_s=None, builtin_rules=True):
        st = _capi.SceneSettings()
        _lib.semsafe_scene_settings_default(ctypes.byref(st))
        if max_objects is not None:
            st.max_objects = max_objects
        if max_rules is not None:
            st.max_rules = max_rules
        if max_age_s is not None:
            st.max_age_s = max_age_s
        st.builtin_rules = 1 if builtin_rules else 0
        out, err = ctypes.c_void_p(), _errbuf()
        _raise(_lib.semsafe_scene_create(cell.handle, ctypes.byref(st), ctypes.byref(out), err, _ERR_LEN),
               err.value.decode(errors="replace"))
        super().__init__(out.value)

    def _check(self, st):
        if st != _capi.OK:
            raise Error(st, _lib.semsafe_scene_last_error(self._h).decode(errors="replace"))

    def set_json(self, scene_json, rules_json=None, stamp_s=0.0):
        sj = scene_json.encode() if isinstance(scene_json, str) else scene_json
        rj = rules_json.encode() if isinstance(rules_json, str) else rules_json
        self._check(_lib.semsafe_scene_set_json(self.handle, sj, rj, float(stamp_s)))

    def set(self, objects, grasps=(), rules=(), stamp_s=0.0, safety_limits=None):
        """Publishes a scene from plain values (no JSON): objects, grasps and rules as dicts, and
        optionally UR-style safety limits {"normal": {"tcp_speed_mps": 0.25, ...}, "reduced": {...},
        "triggers": [{"normal": (0, 1, 0), "offset": 0.5, "arms": [0], "name": "operator_side"}]}
        (omitted limit = none; "arms" omitted = every arm)."""
        objects, grasps, rules = list(objects), list(grasps), list(rules)
        keep = []
        objs = (_capi.SceneObject * max(1, len(objects)))()
        for i, o in enumerate(objects):
            dst = objs[i]
            oid = o["id"].encode() if o.get("id") is not None else None
            keep.append(oid)
            _lib.semsafe_scene_object_default(ctypes.byref(dst), oid)
            if o.get("label") is not None:
                lab = o["label"].encode()
                keep.append(lab)
                dst.label = lab
            dst.attributes = _attribute_bits(o.get("attributes", ()))
            dst.position[:] = [float(x) for x in np.asarray(o.get("position", (0, 0, 0)), dtype=np.float64).reshape(3)]
            dst.rotation[:] = _rotation9(o.get("rotation"), f"objects[{i}]")
            if "vertices" in o:
                v = np.ascontiguousarray(o["vertices"], dtype=np.float64)
                if v.ndim != 2 or v.shape[1] != 3:
                    raise Error(_capi.ERR_SIZE_MISMATCH, f"objects[{i}].vertices must be an (N, 3) array, got {v.shape}")
                keep.append(v)
                dst.shape = _capi.SHAPE_VERTICES
                dst.vertices = _dp(v)
                dst.vertex_count = v.shape[0]
            else:
                dst.shape = _capi.SHAPE_BOX
                dst.box_size[:] = [float(x) for x in np.asarray(o.get("box", (0.1, 0.1, 0.1)), dtype=np.float64).reshape(3)]
            if "up_axis" in o:
                dst.up_axis[:] = [float(x) for x in np.asarray(o["up_axis"], dtype=np.float64).reshape(3)]
            dst.mass_kg = float(o.get("mass_kg", 0.0))
        gr = (_capi.Grasp * max(1, len(grasps)))()
        for i, g in enumerate(grasps):
            gr[i].arm, gr[i].object = int(g["arm"]), int(g["object"])
            gr[i].position[:] = [float(x) for x in np.asarray(g.get("position", (0, 0, 0)), dtype=np.float64).reshape(3)]
            gr[i].rotation[:] = _rotation9(g.get("rotation"), f"grasps[{i}]")
        rl = (_capi.Rule * max(1, len(rules)))()
        for i, r in enumerate(rules):
            kind, subject = r["kind"], r.get("subject", "tool")
            rl[i].kind = _capi.RULE_KINDS.get(kind, kind) if isinstance(kind, str) else int(kind)
            if isinstance(kind, str) and kind not in _capi.RULE_KINDS:
                raise Error(_capi.ERR_INVALID_ARGUMENT, f"rules[{i}].kind '{kind}' is not one of {list(_capi.RULE_KINDS)}")
            if isinstance(subject, str) and subject not in _capi.SUBJECT_KINDS:
                raise Error(_capi.ERR_INVALID_ARGUMENT, f"rules[{i}].subject '{subject}' is not one of {list(_capi.SUBJECT_KINDS)}")
            rl[i].subject_kind = _capi.SUBJECT_KINDS[subject] if isinstance(subject, str) else int(subject)
            rl[i].arm = int(r.get("arm", 0))
            rl[i].object = int(r.get("object", -1))
            rl[i].links = int(r.get("links", 0))
            for k in ("margin_m", "max_tilt_rad", "radius_m", "v_max_mps"):
                setattr(rl[i], k, float(r.get(k, 0.0)))
        d = _capi.SceneDesc()
        _lib.semsafe_scene_desc_default(ctypes.byref(d))
        d.objects, d.object_count = objs, len(objects)
        d.grasps, d.grasp_count = gr, len(grasps)
        d.rules, d.rule_count = rl, len(rules)
        d.stamp_s = float(stamp_s)
        if safety_limits is not None:
            lim, planes = self._safety_limits(safety_limits, keep)
            keep.append(planes)
            d.safety_limits = ctypes.pointer(lim)
        self._check(_lib.semsafe_scene_set(self.handle, ctypes.byref(d)))

    @staticmethod
    def _safety_limits(spec, keep):
        unknown = set(spec) - {"normal", "reduced", "triggers"}
        if unknown:
            raise Error(_capi.ERR_INVALID_ARGUMENT, f"safety_limits: unknown keys {sorted(unknown)}")
        lim = _capi.SafetyLimits()
        _lib.semsafe_safety_limits_default(ctypes.byref(lim))
        for part in ("normal", "reduced"):
            values = dict(spec.get(part, {}))
            bad = set(values) - {"tcp_speed_mps", "elbow_speed_mps", "momentum_kgmps"}
            if bad:
                raise Error(_capi.ERR_INVALID_ARGUMENT, f"safety_limits.{part}: unknown keys {sorted(bad)}")
            for k, v in values.items():
                setattr(getattr(lim, part), k, float(v))
        triggers = list(spec.get("triggers", ()))
        planes = (_capi.TriggerPlane * max(1, len(triggers)))()
        for i, t in enumerate(triggers):
            planes[i].normal[:] = [float(x) for x in np.asarray(t["normal"], dtype=np.float64).reshape(3)]
            planes[i].offset = float(t["offset"])
            arms = t.get("arms")
            planes[i].arm_mask = _capi.ALL_ARMS if arms is None else sum(1 << int(a) for a in arms)
            if t.get("name") is not None:
                nm = t["name"].encode()
                keep.append(nm)
                planes[i].name = nm
        lim.triggers = planes
        lim.trigger_count = len(triggers)
        return lim, planes

    @property
    def published_count(self):
        c = ctypes.c_uint64()
        _raise(_lib.semsafe_scene_published_count(self.handle, ctypes.byref(c)))
        return c.value

    def set_max_age(self, max_age_s):
        st = _lib.semsafe_scene_set_max_age(self.handle, float(max_age_s))
        _raise(st, f"max_age_s = {max_age_s} must be finite and > 0")

    def rule_names(self):
        """Active merged rules of the last publication, e.g. 'not_above(ur5e.held_object, laptop)'."""
        n = ctypes.c_size_t()
        _raise(_lib.semsafe_scene_rule_count(self.handle, ctypes.byref(n)))
        return [_lib.semsafe_scene_rule_name(self._h, k).decode() for k in range(n.value)]


_ACTUATION = {"torque": 0, "velocity": 1, "position": 2}


class Simulator(_Handle):
    """The semsafe simulator of a cell (the plant for examples and tests).

    Simulator(cell, actuation="torque", control_period_s=0.002, hard_stops=True, **settings)
    """
    _destroy = _lib.semsafe_sim_destroy

    def __init__(self, cell, actuation="torque", **settings):
        s = _capi.SimSettings()
        _lib.semsafe_sim_settings_default(ctypes.byref(s))
        if actuation not in _ACTUATION:
            raise Error(_capi.ERR_INVALID_ARGUMENT, f"actuation must be one of {list(_ACTUATION)}")
        s.actuation = _ACTUATION[actuation]
        for k, v in settings.items():
            if k in ("integrator",):
                v = {"semi_implicit_euler": 0, "rk4": 1}.get(v, v)
            if k == "hard_stops":
                v = 1 if v else 0
            if k not in dict(_capi.SimSettings._fields_) or k == "struct_size":
                raise Error(_capi.ERR_INVALID_ARGUMENT, f"unknown simulator setting '{k}'")
            setattr(s, k, v)
        out, err = ctypes.c_void_p(), _errbuf()
        _raise(_lib.semsafe_sim_create(cell.handle, ctypes.byref(s), ctypes.byref(out), err, _ERR_LEN),
               err.value.decode(errors="replace"))
        super().__init__(out.value)
        self.dof = cell.dof
        self.arm_count = cell.arm_count

    def _check(self, st):
        if st != _capi.OK:
            raise Error(st, _lib.semsafe_sim_last_error(self._h).decode(errors="replace"))

    def set_state(self, q, qd=None):
        qa = _vec(q, self.dof, "q")
        qda = _vec(np.zeros(self.dof) if qd is None else qd, self.dof, "qd")
        self._check(_lib.semsafe_sim_set_state(self.handle, _dp(qa), _dp(qda), self.dof))

    def state(self):
        """(q, qd) as new arrays."""
        q, qd = np.empty(self.dof), np.empty(self.dof)
        self._check(_lib.semsafe_sim_get_state(self.handle, _dp(q), _dp(qd), self.dof))
        return q, qd

    def set_command(self, u):
        ua = _vec(u, self.dof, "command")
        self._check(_lib.semsafe_sim_set_command(self.handle, _dp(ua), self.dof))

    def step(self, period_s=0.0):
        self._check(_lib.semsafe_sim_step(self.handle, float(period_s)))

    @property
    def time(self):
        t = ctypes.c_double()
        self._check(_lib.semsafe_sim_time(self.handle, ctypes.byref(t)))
        return t.value

    def tcp_pose(self, arm):
        """(position (3,), rotation (3, 3)) of arm's TCP in the world frame."""
        p, r = np.empty(3), np.empty(9)
        st = _lib.semsafe_sim_tcp_pose(self.handle, arm, _dp(p), _dp(r))
        if st != _capi.OK:
            raise Error(st, f"arm {arm} out of range")
        return p, r.reshape(3, 3)

    def events(self, arm):
        ev = ctypes.c_uint32()
        st = _lib.semsafe_sim_events(self.handle, arm, ctypes.byref(ev))
        if st != _capi.OK:
            raise Error(st, f"arm {arm} out of range")
        return ev.value


__all__ = ["Cell", "Model", "Filter", "Scene", "Simulator", "Error", "steady_time_s", "filter_settings", "version", "abi_version",
           "status_string", "models_dir", "CATEGORIES", "OUTCOMES", "library_path", "__version__"]
