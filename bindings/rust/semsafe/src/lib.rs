//! Safe wrapper of the semsafe C ABI (`semsafe-sys`): owned handles freed on `Drop`, `Result`
//! with the library's status and message, slices in and out.
//!
//! ```no_run
//! let cell = semsafe::Cell::load("models/cells/dual_ur.json")?;
//! let mut f = semsafe::Filter::new(&cell, semsafe::Level::Torque, None, &semsafe::Environment::default())?;
//! let (q, qd, mut u) = (vec![0.0; 12], vec![0.0; 12], vec![0.0; 12]);
//! f.step(&q, &qd, &semsafe::Nominal::Hold, None, &mut u)?;
//! # Ok::<(), semsafe::Error>(())
//! ```
//!
//! Threading: `Filter` and `Simulator` are `Send` (move them to the control thread) but not `Sync`;
//! `Model` and `Cell` are immutable and `Send + Sync`. `Filter::step` with `Nominal` borrowing
//! caller-owned slices allocates nothing (the C step is allocation-free); `diagnostics()` neither.
use semsafe_sys as sys;
use std::ffi::{CStr, CString};
use std::os::raw::c_char;
use std::path::Path;
use std::ptr;
use std::sync::Arc;

/// A failed call: the `semsafe_status_t` value and the library's message.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    pub status: i32,
    pub message: String,
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", status_string(self.status), self.message)
    }
}
impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;

pub fn status_string(status: i32) -> String {
    unsafe { CStr::from_ptr(sys::semsafe_status_string(status)) }.to_string_lossy().into_owned()
}

/// Library version (MAJOR*10000 + MINOR*100 + PATCH); `check_version()` compares it with the
/// header version `semsafe-sys` was written for.
pub fn version() -> u32 {
    unsafe { sys::semsafe_version() }
}

pub fn check_version() -> Result<()> {
    let v = version();
    let abi = unsafe { sys::semsafe_abi_version() };
    if v / 10000 != sys::SEMSAFE_VERSION_MAJOR || (v / 100) % 100 < sys::SEMSAFE_VERSION_MINOR || abi != sys::SEMSAFE_ABI_VERSION {
        return Err(Error { status: sys::SEMSAFE_ERR_WRONG_STATE, message: format!("library version {v} (ABI {abi}) does not match the binding ({})", sys::SEMSAFE_VERSION_NUMBER) });
    }
    Ok(())
}

const ERR_LEN: usize = 512;

fn cstr(s: &str) -> Result<CString> {
    CString::new(s).map_err(|_| Error { status: sys::SEMSAFE_ERR_INVALID_ARGUMENT, message: "string contains a NUL byte".into() })
}
fn path_cstr(p: &Path) -> Result<CString> {
    cstr(p.to_str().ok_or(Error { status: sys::SEMSAFE_ERR_INVALID_ARGUMENT, message: "path is not UTF-8".into() })?)
}
fn check(status: i32, buf: &[c_char]) -> Result<()> {
    if status == sys::SEMSAFE_OK {
        return Ok(());
    }
    let message = unsafe { CStr::from_ptr(buf.as_ptr()) }.to_string_lossy().into_owned();
    Err(Error { status, message })
}
fn check_msg(status: i32, msg: *const c_char) -> Result<()> {
    if status == sys::SEMSAFE_OK {
        return Ok(());
    }
    let message = if msg.is_null() { String::new() } else { unsafe { CStr::from_ptr(msg) }.to_string_lossy().into_owned() };
    Err(Error { status, message })
}

/// One robot (immutable).
pub struct Model(*mut sys::semsafe_model_t);
unsafe impl Send for Model {}
unsafe impl Sync for Model {}
impl Drop for Model {
    fn drop(&mut self) {
        unsafe { sys::semsafe_model_destroy(self.0) }
    }
}

impl Model {
    pub fn load_json(path: impl AsRef<Path>) -> Result<Self> {
        let p = path_cstr(path.as_ref())?;
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_model_load_json_file(p.as_ptr(), &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Model(out))
    }
    pub fn load_urdf(path: impl AsRef<Path>) -> Result<Self> {
        let p = path_cstr(path.as_ref())?;
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_model_load_urdf_file(p.as_ptr(), ptr::null(), &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Model(out))
    }
    pub fn from_urdf_str(xml: &str) -> Result<Self> {
        let x = cstr(xml)?;
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_model_load_urdf_string(x.as_ptr(), ptr::null(), &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Model(out))
    }
    pub fn dof(&self) -> usize {
        let mut n = 0;
        unsafe { sys::semsafe_model_dof(self.0, &mut n) };
        n
    }
    pub fn name(&self) -> String {
        unsafe { CStr::from_ptr(sys::semsafe_model_name(self.0)) }.to_string_lossy().into_owned()
    }
}

/// Robots placed in a work cell (immutable).
pub struct Cell(*mut sys::semsafe_cell_t);
unsafe impl Send for Cell {}
unsafe impl Sync for Cell {}
impl Drop for Cell {
    fn drop(&mut self) {
        unsafe { sys::semsafe_cell_destroy(self.0) }
    }
}

impl Cell {
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let p = path_cstr(path.as_ref())?;
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_cell_load_file(p.as_ptr(), &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Cell(out))
    }
    pub fn from_model(model: &Model, table_height: f64) -> Result<Self> {
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_cell_from_model(model.0, table_height, &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Cell(out))
    }
    pub fn dof(&self) -> usize {
        let mut n = 0;
        unsafe { sys::semsafe_cell_dof(self.0, &mut n) };
        n
    }
    pub fn arm_count(&self) -> usize {
        let mut n = 0;
        unsafe { sys::semsafe_cell_arm_count(self.0, &mut n) };
        n
    }
    /// (name, dof, offset in the stacked arrays) of `arm`.
    pub fn arm(&self, arm: usize) -> Result<(String, usize, usize)> {
        let (mut d, mut o) = (0, 0);
        check_msg(unsafe { sys::semsafe_cell_arm_info(self.0, arm, &mut d, &mut o) }, ptr::null())?;
        let name = unsafe { CStr::from_ptr(sys::semsafe_cell_arm_name(self.0, arm)) }.to_string_lossy().into_owned();
        Ok((name, d, o))
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Velocity,
    Torque,
}

/// Filter settings: the library defaults (`Settings::default()`), fields public.
pub type Settings = sys::semsafe_filter_settings_t;
pub fn default_settings() -> Settings {
    let mut s = Settings::default();
    unsafe { sys::semsafe_filter_settings_default(&mut s) };
    s
}

/// A sphere moving with constant velocity (world frame).
#[derive(Clone, Debug)]
pub struct MovingSphere {
    pub name: String,
    pub center: [f64; 3],
    pub radius: f64,
    pub velocity: [f64; 3],
}

/// The static environment: table, workspace box, convex obstacles (vertex lists), moving spheres.
#[derive(Clone, Debug)]
pub struct Environment {
    pub table: bool,
    pub workspace: Option<([f64; 3], [f64; 3])>,
    pub obstacles: Vec<(String, Vec<[f64; 3]>)>,
    pub moving: Vec<MovingSphere>,
}
impl Default for Environment {
    fn default() -> Self {
        Environment { table: true, workspace: None, obstacles: Vec::new(), moving: Vec::new() }
    }
}

// Builds the C environment; the returned owners keep the pointed-to data alive.
fn c_environment(env: &Environment) -> Result<(sys::semsafe_environment_t, Vec<CString>, Vec<sys::semsafe_obstacle_t>, Vec<sys::semsafe_moving_sphere_t>)> {
    let mut e = std::mem::MaybeUninit::<sys::semsafe_environment_t>::zeroed();
    unsafe { sys::semsafe_environment_default(e.as_mut_ptr()) };
    let mut e = unsafe { e.assume_init() };
    e.table = env.table as i32;
    if let Some((lo, hi)) = env.workspace {
        e.workspace_enabled = 1;
        e.workspace_min = lo;
        e.workspace_max = hi;
    }
    let mut names = Vec::new();
    for (n, _) in &env.obstacles {
        names.push(cstr(n)?);
    }
    let mut moving_names = Vec::new();
    for m in &env.moving {
        moving_names.push(cstr(&m.name)?);
    }
    let obs: Vec<_> = env
        .obstacles
        .iter()
        .zip(&names)
        .map(|((_, v), n)| sys::semsafe_obstacle_t { vertices: v.as_ptr() as *const f64, vertex_count: v.len(), name: n.as_ptr() })
        .collect();
    let mov: Vec<_> = env
        .moving
        .iter()
        .zip(&moving_names)
        .map(|(m, n)| sys::semsafe_moving_sphere_t { center: m.center, radius: m.radius, velocity: m.velocity, name: n.as_ptr() })
        .collect();
    e.obstacles = if obs.is_empty() { ptr::null() } else { obs.as_ptr() };
    e.obstacle_count = obs.len();
    e.moving = if mov.is_empty() { ptr::null() } else { mov.as_ptr() };
    e.moving_count = mov.len();
    names.extend(moving_names);
    Ok((e, names, obs, mov))
}

/// A task-space target of one arm's TCP (world frame).
pub type Target = sys::semsafe_task_target_t;
/// An active target: position [m] and a row-major rotation matrix.
pub fn target(position: [f64; 3], rotation_row_major: [f64; 9]) -> Target {
    let mut t = Target::default();
    unsafe { sys::semsafe_task_target_set(&mut t, position.as_ptr(), rotation_row_major.as_ptr()) };
    t
}
/// An active target with a quaternion (w, x, y, z).
pub fn target_quaternion(position: [f64; 3], wxyz: [f64; 4]) -> Target {
    Target { active: 1, rotation_kind: sys::SEMSAFE_ROTATION_QUATERNION, position, quaternion: wxyz, ..Target::default() }
}

/// The nominal input of a step (borrowed: nothing is allocated per step).
pub enum Nominal<'a> {
    /// every arm holds its null-space posture
    Hold,
    /// one target per arm (an inactive `Target::default()` holds that arm)
    Targets(&'a [Target]),
    /// the caller's joint command (q̇ or Γ), length dof
    Joint(&'a [f64]),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Nominal,
    Modified,
    Slack,
    Fallback,
}

/// Diagnostics of the last step (h_min indexed by category: lim, self, env, sem).
pub type Diagnostics = sys::semsafe_diagnostics_t;

pub struct Filter {
    raw: *mut sys::semsafe_filter_t,
    dof: usize,
    // the attached scene's handle stays alive while attached (dropped after the filter)
    scene: Option<Arc<SceneRaw>>,
}
unsafe impl Send for Filter {}
impl Drop for Filter {
    fn drop(&mut self) {
        unsafe { sys::semsafe_filter_destroy(self.raw) }
    }
}

impl Filter {
    pub fn new(cell: &Cell, level: Level, settings: Option<&Settings>, env: &Environment) -> Result<Self> {
        check_version()?;
        let (e, _names, _obs, _mov) = c_environment(env)?;
        let s = settings.copied().unwrap_or_else(default_settings);
        let lv = if level == Level::Torque { sys::SEMSAFE_LEVEL_TORQUE } else { sys::SEMSAFE_LEVEL_VELOCITY };
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_filter_create(cell.0, lv, &s, &e, &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Filter { raw: out, dof: cell.dof(), scene: None })
    }
    pub fn dof(&self) -> usize {
        self.dof
    }
    fn last(&self, st: i32) -> Result<()> {
        check_msg(st, unsafe { sys::semsafe_filter_last_error(self.raw) })
    }
    /// The settings in force.
    pub fn settings(&self) -> Settings {
        let mut s = Settings { struct_size: std::mem::size_of::<Settings>() as u32, ..Default::default() };
        unsafe { sys::semsafe_filter_get_settings(self.raw, &mut s) };
        s
    }
    /// Changes tunables between steps; the creation-time capacities must stay (Err otherwise).
    pub fn update_settings(&mut self, s: &Settings) -> Result<()> {
        let st = unsafe { sys::semsafe_filter_update_settings(self.raw, s) };
        self.last(st)
    }
    /// UR-style reduced mode for every arm (the attached scene's reduced limit set).
    pub fn set_reduced_mode(&mut self, reduced: bool) {
        unsafe { sys::semsafe_filter_set_reduced_mode(self.raw, reduced as i32) };
    }
    /// Gravity compensation g(q) [N·m] into `torque` (both length dof). Allocation-free.
    pub fn gravity(&mut self, q: &[f64], torque: &mut [f64]) -> Result<()> {
        let st = unsafe { sys::semsafe_filter_gravity(self.raw, q.as_ptr(), q.len(), torque.as_mut_ptr(), torque.len()) };
        self.last(st)
    }
    /// Feeds the C_sem rows from `scene` (`None` detaches); `policy` None = the defaults. The scene
    /// keeps publishing through its own handle (on one writer thread) while this filter steps.
    pub fn attach_scene(&mut self, scene: Option<&Scene>, policy: Option<&StalePolicy>) -> Result<()> {
        let p = policy.copied().unwrap_or_else(default_stale_policy);
        let raw = scene.map_or(ptr::null_mut(), |s| s.inner.0);
        let st = unsafe { sys::semsafe_filter_attach_scene(self.raw, raw, &p) };
        self.last(st)?;
        self.scene = scene.map(|s| s.inner.clone());
        Ok(())
    }
    pub fn set_environment(&mut self, env: &Environment) -> Result<()> {
        let (e, _names, _obs, _mov) = c_environment(env)?;
        let st = unsafe { sys::semsafe_filter_set_environment(self.raw, &e) };
        check_msg(st, unsafe { sys::semsafe_filter_last_error(self.raw) })
    }
    /// One control step into `command` (length dof). On Err, `command` holds the braking command
    /// when its length is dof (never a replayed one); enough consecutive rejections latch a
    /// protective stop (Err with SEMSAFE_ERR_PROTECTIVE_STOP, braking) until
    /// `reset_protective_stop`. Allocation-free.
    pub fn step(&mut self, q: &[f64], qd: &[f64], nominal: &Nominal, posture: Option<&[f64]>, command: &mut [f64]) -> Result<()> {
        if q.len() != qd.len() {
            // the library brakes from what it can use (q only) and counts the rejection
            let _ = unsafe { sys::semsafe_filter_step(self.raw, q.as_ptr(), std::ptr::null(), q.len(), std::ptr::null(), command.as_mut_ptr(), command.len()) };
            return Err(Error { status: sys::SEMSAFE_ERR_SIZE_MISMATCH, message: format!("q has {} and qd {} elements", q.len(), qd.len()) });
        }
        let mut n = std::mem::MaybeUninit::<sys::semsafe_nominal_t>::zeroed();
        unsafe { sys::semsafe_nominal_default(n.as_mut_ptr()) };
        let mut n = unsafe { n.assume_init() };
        match nominal {
            Nominal::Hold => {}
            Nominal::Targets(t) => {
                n.targets = t.as_ptr();
                n.target_count = t.len();
            }
            Nominal::Joint(u) => {
                n.source = sys::SEMSAFE_NOMINAL_JOINT_COMMAND;
                n.joint_command = u.as_ptr();
                n.joint_command_size = u.len();
            }
        }
        if let Some(p) = posture {
            n.posture = p.as_ptr();
            n.posture_size = p.len();
        }
        let st = unsafe { sys::semsafe_filter_step(self.raw, q.as_ptr(), qd.as_ptr(), q.len(), &n, command.as_mut_ptr(), command.len()) };
        check_msg(st, unsafe { sys::semsafe_filter_last_error(self.raw) })
    }
    /// Clears a latched protective stop and the rejection count; the next step filters again.
    pub fn reset_protective_stop(&mut self) -> Result<()> {
        check_msg(unsafe { sys::semsafe_filter_reset_protective_stop(self.raw) }, unsafe { sys::semsafe_filter_last_error(self.raw) })
    }
    pub fn diagnostics(&self) -> Diagnostics {
        let mut d = Diagnostics { struct_size: std::mem::size_of::<Diagnostics>() as u32, ..Default::default() };
        unsafe { sys::semsafe_filter_get_diagnostics(self.raw, &mut d) };
        d
    }
    pub fn outcome(&self) -> Outcome {
        match self.diagnostics().outcome {
            0 => Outcome::Nominal,
            1 => Outcome::Modified,
            2 => Outcome::Slack,
            _ => Outcome::Fallback,
        }
    }
    /// Names of the active rows of the last step (allocates the strings).
    pub fn active_row_names(&self) -> Vec<String> {
        let d = self.diagnostics();
        (0..d.active_rows.max(0) as usize)
            .filter_map(|k| {
                let p = unsafe { sys::semsafe_filter_active_row_name(self.raw, k) };
                (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
            })
            .collect()
    }
}

/// What the filter does while its scene is stale.
pub type StalePolicy = sys::semsafe_stale_policy_t;
pub fn default_stale_policy() -> StalePolicy {
    let mut p = StalePolicy::default();
    unsafe { sys::semsafe_stale_policy_default(&mut p) };
    p
}

/// Seconds on the steady clock the scene stamps use.
pub fn steady_time_s() -> f64 {
    unsafe { sys::semsafe_steady_time_s() }
}

struct SceneRaw(*mut sys::semsafe_scene_t);
// The C scene is built for one writer thread and one reader (the attached filter's step); the
// writer functions take `&mut Scene`, the reader side is only reached through `Filter`.
unsafe impl Send for SceneRaw {}
unsafe impl Sync for SceneRaw {}
impl Drop for SceneRaw {
    fn drop(&mut self) {
        unsafe { sys::semsafe_scene_destroy(self.0) }
    }
}

/// Shape of a plain-struct scene object (object frame).
#[derive(Clone, Debug)]
pub enum Shape {
    Box([f64; 3]),
    Vertices(Vec<[f64; 3]>),
}

/// A scene object for `Scene::set` (attributes: `sys::SEMSAFE_ATTR_*` bits).
#[derive(Clone, Debug)]
pub struct SceneObject {
    pub id: String,
    pub label: Option<String>,
    pub attributes: u32,
    pub position: [f64; 3],
    pub rotation: [f64; 9],
    pub shape: Shape,
    pub up_axis: [f64; 3],
    pub mass_kg: f64,
}
impl SceneObject {
    pub fn new(id: &str, position: [f64; 3], shape: Shape, attributes: u32) -> Self {
        SceneObject { id: id.into(), label: None, attributes, position, rotation: IDENTITY, shape, up_axis: [0.0, 0.0, 1.0], mass_kg: 0.0 }
    }
}
pub const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
pub type Grasp = sys::semsafe_grasp_t;
/// One UR-style limit set (f64::INFINITY = no limit); see semsafe.h for the ranges.
pub type LimitSet = sys::semsafe_limit_set_t;
pub const NO_LIMITS: LimitSet = LimitSet { tcp_speed_mps: f64::INFINITY, elbow_speed_mps: f64::INFINITY, momentum_kgmps: f64::INFINITY };

/// A "trigger reduced mode" plane: an arm whose TCP p has normal·p > offset runs under the reduced set.
#[derive(Clone, Debug)]
pub struct TriggerPlane {
    pub normal: [f64; 3],
    pub offset: f64,
    /// bit a = arm a; sys::SEMSAFE_ALL_ARMS = every arm
    pub arm_mask: u32,
    pub name: Option<String>,
}

/// Safety limits published with a scene (the plain-struct form of "safety_limits").
#[derive(Clone, Debug)]
pub struct SafetyLimits {
    pub normal: LimitSet,
    pub reduced: LimitSet,
    pub triggers: Vec<TriggerPlane>,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        SafetyLimits { normal: NO_LIMITS, reduced: NO_LIMITS, triggers: Vec::new() }
    }
}
pub type Rule = sys::semsafe_rule_t;

/// The semantic scene of a cell: publishes (JSON or plain structs) wait-free to one attached filter.
pub struct Scene {
    inner: Arc<SceneRaw>,
}

impl Scene {
    /// `settings` None = defaults (32 objects, 128 rules, max age 0.5 s, built-in rules on).
    pub fn new(cell: &Cell, settings: Option<&sys::semsafe_scene_settings_t>) -> Result<Self> {
        let s = settings.copied().unwrap_or_else(default_scene_settings);
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_scene_create(cell.0, &s, &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Scene { inner: Arc::new(SceneRaw(out)) })
    }
    fn last(&self, st: i32) -> Result<()> {
        check_msg(st, unsafe { sys::semsafe_scene_last_error(self.inner.0) })
    }
    /// "semsafe.scene/1" + optional "semsafe.rules/1" text; stamp_s ≤ 0 = now.
    pub fn set_json(&mut self, scene_json: &str, rules_json: Option<&str>, stamp_s: f64) -> Result<()> {
        let sj = cstr(scene_json)?;
        let rj = rules_json.map(cstr).transpose()?;
        let st = unsafe { sys::semsafe_scene_set_json(self.inner.0, sj.as_ptr(), rj.as_ref().map_or(ptr::null(), |c| c.as_ptr()), stamp_s) };
        self.last(st)
    }
    /// Plain data, no text parsing.
    pub fn set(&mut self, objects: &[SceneObject], grasps: &[Grasp], rules: &[Rule], stamp_s: f64) -> Result<()> {
        self.set_with_limits(objects, grasps, rules, None, stamp_s)
    }
    /// Plain data with optional UR-style safety limits (merged by strictness with the built-in rules).
    pub fn set_with_limits(&mut self, objects: &[SceneObject], grasps: &[Grasp], rules: &[Rule], limits: Option<&SafetyLimits>,
                           stamp_s: f64) -> Result<()> {
        let mut ids = Vec::with_capacity(objects.len() * 2);
        for o in objects {
            ids.push(cstr(&o.id)?);
            ids.push(cstr(o.label.as_deref().unwrap_or(&o.id))?);
        }
        let objs: Vec<sys::semsafe_scene_object_t> = objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let mut c = std::mem::MaybeUninit::<sys::semsafe_scene_object_t>::zeroed();
                unsafe { sys::semsafe_scene_object_default(c.as_mut_ptr(), ids[2 * i].as_ptr()) };
                let mut c = unsafe { c.assume_init() };
                c.label = ids[2 * i + 1].as_ptr();
                c.attributes = o.attributes;
                c.position = o.position;
                c.rotation = o.rotation;
                match &o.shape {
                    Shape::Box(size) => {
                        c.shape = sys::SEMSAFE_SHAPE_BOX;
                        c.box_size = *size;
                    }
                    Shape::Vertices(v) => {
                        c.shape = sys::SEMSAFE_SHAPE_VERTICES;
                        c.vertices = v.as_ptr() as *const f64;
                        c.vertex_count = v.len();
                    }
                }
                c.up_axis = o.up_axis;
                c.mass_kg = o.mass_kg;
                c
            })
            .collect();
        let mut d = std::mem::MaybeUninit::<sys::semsafe_scene_desc_t>::zeroed();
        unsafe { sys::semsafe_scene_desc_default(d.as_mut_ptr()) };
        let mut d = unsafe { d.assume_init() };
        d.objects = objs.as_ptr();
        d.object_count = objs.len();
        d.grasps = grasps.as_ptr();
        d.grasp_count = grasps.len();
        d.rules = rules.as_ptr();
        d.rule_count = rules.len();
        d.stamp_s = stamp_s;
        let names = match limits {
            Some(l) => l.triggers.iter().map(|t| t.name.as_deref().map(cstr).transpose()).collect::<Result<Vec<_>>>()?,
            None => Vec::new(),
        };
        let planes: Vec<sys::semsafe_trigger_plane_t> = limits
            .map(|l| {
                l.triggers
                    .iter()
                    .zip(&names)
                    .map(|(t, n)| sys::semsafe_trigger_plane_t {
                        normal: t.normal,
                        offset: t.offset,
                        arm_mask: t.arm_mask,
                        name: n.as_ref().map_or(ptr::null(), |c| c.as_ptr()),
                    })
                    .collect()
            })
            .unwrap_or_default();
        let mut lim = std::mem::MaybeUninit::<sys::semsafe_safety_limits_t>::zeroed();
        unsafe { sys::semsafe_safety_limits_default(lim.as_mut_ptr()) };
        let mut lim = unsafe { lim.assume_init() };
        if let Some(l) = limits {
            lim.normal = l.normal;
            lim.reduced = l.reduced;
            lim.triggers = planes.as_ptr();
            lim.trigger_count = planes.len();
            d.safety_limits = &lim;
        }
        let st = unsafe { sys::semsafe_scene_set(self.inner.0, &d) };
        self.last(st)
    }
    pub fn published_count(&self) -> u64 {
        let mut c = 0;
        unsafe { sys::semsafe_scene_published_count(self.inner.0, &mut c) };
        c
    }
    pub fn set_max_age(&self, max_age_s: f64) -> Result<()> {
        check_msg(unsafe { sys::semsafe_scene_set_max_age(self.inner.0, max_age_s) }, ptr::null())
    }
    /// Active merged rules of the last publication ("not_above(ur5e.held_object, laptop)").
    pub fn rule_names(&self) -> Vec<String> {
        let mut n = 0;
        unsafe { sys::semsafe_scene_rule_count(self.inner.0, &mut n) };
        (0..n)
            .filter_map(|k| {
                let p = unsafe { sys::semsafe_scene_rule_name(self.inner.0, k) };
                (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
            })
            .collect()
    }
}

pub fn default_scene_settings() -> sys::semsafe_scene_settings_t {
    let mut s = sys::semsafe_scene_settings_t::default();
    unsafe { sys::semsafe_scene_settings_default(&mut s) };
    s
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actuation {
    Torque,
    Velocity,
    Position,
}

/// The semsafe simulator (the plant for examples and tests).
pub struct Simulator {
    raw: *mut sys::semsafe_sim_t,
    dof: usize,
}
unsafe impl Send for Simulator {}
impl Drop for Simulator {
    fn drop(&mut self) {
        unsafe { sys::semsafe_sim_destroy(self.raw) }
    }
}

impl Simulator {
    pub fn new(cell: &Cell, actuation: Actuation, hard_stops: bool) -> Result<Self> {
        let mut s = sys::semsafe_sim_settings_t::default();
        unsafe { sys::semsafe_sim_settings_default(&mut s) };
        s.actuation = match actuation {
            Actuation::Torque => sys::SEMSAFE_ACTUATION_TORQUE,
            Actuation::Velocity => sys::SEMSAFE_ACTUATION_VELOCITY,
            Actuation::Position => sys::SEMSAFE_ACTUATION_POSITION,
        };
        s.hard_stops = hard_stops as i32;
        let mut out = ptr::null_mut();
        let mut err = [0 as c_char; ERR_LEN];
        check(unsafe { sys::semsafe_sim_create(cell.0, &s, &mut out, err.as_mut_ptr(), ERR_LEN) }, &err)?;
        Ok(Simulator { raw: out, dof: cell.dof() })
    }
    fn last(&self, st: i32) -> Result<()> {
        check_msg(st, unsafe { sys::semsafe_sim_last_error(self.raw) })
    }
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) -> Result<()> {
        if q.len() != qd.len() {
            return Err(Error { status: sys::SEMSAFE_ERR_SIZE_MISMATCH, message: "q and qd differ in length".into() });
        }
        let st = unsafe { sys::semsafe_sim_set_state(self.raw, q.as_ptr(), qd.as_ptr(), q.len()) };
        self.last(st)
    }
    pub fn state(&self, q: &mut [f64], qd: &mut [f64]) -> Result<()> {
        if q.len() != qd.len() {
            return Err(Error { status: sys::SEMSAFE_ERR_SIZE_MISMATCH, message: "q and qd differ in length".into() });
        }
        check_msg(unsafe { sys::semsafe_sim_get_state(self.raw, q.as_mut_ptr(), qd.as_mut_ptr(), q.len()) }, ptr::null())
    }
    pub fn set_command(&mut self, u: &[f64]) -> Result<()> {
        let st = unsafe { sys::semsafe_sim_set_command(self.raw, u.as_ptr(), u.len()) };
        self.last(st)
    }
    /// Advances by `period_s` (0 = the control period).
    pub fn step(&mut self, period_s: f64) -> Result<()> {
        let st = unsafe { sys::semsafe_sim_step(self.raw, period_s) };
        self.last(st)
    }
    /// (position, row-major rotation) of `arm`'s TCP.
    pub fn tcp_pose(&self, arm: usize) -> Result<([f64; 3], [f64; 9])> {
        let (mut p, mut r) = ([0.0; 3], [0.0; 9]);
        check_msg(unsafe { sys::semsafe_sim_tcp_pose(self.raw, arm, p.as_mut_ptr(), r.as_mut_ptr()) }, ptr::null())?;
        Ok((p, r))
    }
    pub fn dof(&self) -> usize {
        self.dof
    }
}
