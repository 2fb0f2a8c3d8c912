// Mirrors tests/capi through the safe wrapper: bad input → Err with status and message, the
// braking command written, and the closed loop (each TCP driven into the other arm) with h ≥ 0.
use semsafe::*;
use semsafe_sys as sys;

fn models() -> String {
    std::env::var("SEMSAFE_MODELS_DIR").unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../models").to_string())
}
const HOME: [f64; 12] = [0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0];

#[test]
fn loading_errors_carry_status_and_message() {
    let e = Model::load_json("/nonexistent/robot.json").err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_IO);
    assert!(e.message.contains("/nonexistent/robot.json"));
    let e = Model::from_urdf_str("<robot name='x'><link name=").err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_PARSE);
    assert!(Cell::load("/nonexistent/cell.json").is_err());
    let m = Model::load_json(format!("{}/robots/ur5e.json", models())).unwrap();
    assert_eq!(m.dof(), 6);
    let c = Cell::from_model(&m, 0.0).unwrap();
    drop(m); // the cell keeps its own copy
    assert_eq!(c.dof(), 6);
}

#[test]
fn step_rejects_bad_input_and_keeps_the_safe_command() {
    check_version().unwrap();
    let cell = Cell::load(format!("{}/cells/dual_ur.json", models())).unwrap();
    assert_eq!(cell.arm(1).unwrap(), ("ur10e".to_string(), 6, 6));
    let mut f = Filter::new(&cell, Level::Torque, None, &Environment::default()).unwrap();
    let qd = [0.0; 12];
    let mut u = [0.0; 12];
    f.step(&HOME, &qd, &Nominal::Hold, None, &mut u).unwrap();
    let safe = u;
    let mut bad = HOME;
    bad[3] = f64::NAN;
    let e = f.step(&bad, &qd, &Nominal::Hold, None, &mut u).err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_NOT_FINITE);
    assert!(e.message.contains("q[3]"), "{}", e.message);
    assert_eq!(u, safe);
    let e = f.step(&HOME[..11], &qd[..11], &Nominal::Hold, None, &mut u).err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_SIZE_MISMATCH);
    let e = f.step(&HOME, &qd, &Nominal::Targets(&[Target::default()]), None, &mut u).err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_SIZE_MISMATCH);
    let t = [target_quaternion([0.4, 0.2, 0.4], [0.0; 4]), Target::default()];
    assert_eq!(f.step(&HOME, &qd, &Nominal::Targets(&t), None, &mut u).err().unwrap().status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    let jc = [f64::INFINITY; 12];
    assert_eq!(f.step(&HOME, &qd, &Nominal::Joint(&jc), None, &mut u).err().unwrap().status, sys::SEMSAFE_ERR_NOT_FINITE);
    assert_eq!(u, safe);
    let d = f.diagnostics();
    assert_eq!(d.steps, 1);
    assert_eq!(d.rejected_steps, 5);
    assert_eq!(f.outcome(), Outcome::Fallback);
    let mut env = Environment::default();
    env.obstacles.push(("flat".into(), vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]));
    let e = f.set_environment(&env).err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    assert!(e.message.contains("flat"), "{}", e.message);
}

#[test]
fn closed_loop_keeps_barriers() {
    let cell = Cell::load(format!("{}/cells/dual_ur.json", models())).unwrap();
    let mut env = Environment::default();
    let boxv: Vec<[f64; 3]> = (0..8).map(|i| [if i & 1 != 0 { 0.7 } else { 0.4 }, if i & 2 != 0 { 0.45 } else { 0.25 }, if i & 4 != 0 { 0.03 } else { 0.0 }]).collect();
    env.obstacles.push(("laptop".into(), boxv));
    let mut f = Filter::new(&cell, Level::Torque, None, &env).unwrap();
    let mut sim = Simulator::new(&cell, Actuation::Torque, false).unwrap();
    sim.set_state(&HOME, &[0.0; 12]).unwrap();
    let (p0, r0) = sim.tcp_pose(0).unwrap();
    let (p1, r1) = sim.tcp_pose(1).unwrap();
    let targets = [target(p1, r0), target(p0, r1)];
    let (mut q, mut qd, mut u) = ([0.0; 12], [0.0; 12], [0.0; 12]);
    let mut min_h = [f64::INFINITY; 4];
    let mut modified = 0;
    let mut named = 0;
    for _ in 0..1000 {
        sim.state(&mut q, &mut qd).unwrap();
        f.step(&q, &qd, &Nominal::Targets(&targets), None, &mut u).unwrap();
        let d = f.diagnostics();
        for c in 0..4 {
            min_h[c] = min_h[c].min(d.h_min[c]);
        }
        modified += (f.outcome() != Outcome::Nominal) as i32;
        named += f.active_row_names().iter().filter(|n| n.starts_with("C_")).count();
        sim.set_command(&u).unwrap();
        sim.step(0.0).unwrap();
    }
    println!("rust closed loop: min h {min_h:?}, {modified} modified steps");
    assert!(min_h[0] >= -1e-6 && min_h[1] >= -1e-6 && min_h[2] >= -1e-6);
    assert!(min_h[1] < 0.05);
    assert!(modified > 100 && named > 0);
}

#[test]
fn a_sensor_fault_latches_a_protective_stop_that_brakes_the_plant() {
    // torque level on the simulator, both shoulder pans turning at 0.6 rad/s, 10 good steps; then
    // q[3] is NaN for 40 steps (a dead encoder): every step is rejected with the braking command
    // (from the model's prediction of the state: the arm slows and is held against gravity, never
    // a replayed command), the 25th latches the stop; valid input while stopped still brakes (Err
    // PROTECTIVE_STOP) and the plant comes to rest where it is; after the reset the filter runs again
    let cell = Cell::load(format!("{}/cells/dual_ur.json", models())).unwrap();
    let mut f = Filter::new(&cell, Level::Torque, None, &Environment::default()).unwrap();
    assert_eq!(f.settings().protective_stop_after, 25);
    let mut sim = Simulator::new(&cell, Actuation::Torque, false).unwrap();
    let mut qd0 = [0.0; 12];
    qd0[0] = 0.6;
    qd0[6] = -0.6;
    sim.set_state(&HOME, &qd0).unwrap();
    let (mut q, mut qd, mut u) = ([0.0; 12], [0.0; 12], [0.0; 12]);
    for _ in 0..10 {
        sim.state(&mut q, &mut qd).unwrap();
        f.step(&q, &qd, &Nominal::Hold, None, &mut u).unwrap();
        sim.set_command(&u).unwrap();
        sim.step(0.0).unwrap();
    }
    sim.state(&mut q, &mut qd).unwrap();
    let speed_at_fault = qd.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for k in 0..40 {
        sim.state(&mut q, &mut qd).unwrap();
        q[3] = f64::NAN;
        let e = f.step(&q, &qd, &Nominal::Hold, None, &mut u).err().unwrap();
        assert_eq!(e.status, sys::SEMSAFE_ERR_NOT_FINITE, "step {k}: {}", e.message);
        let d = f.diagnostics();
        assert_eq!(d.consecutive_rejections, k + 1);
        assert_eq!(d.protective_stop != 0, k + 1 >= 25, "step {k}");
        assert_eq!(d.braking, 1);
        assert!(u.iter().all(|x| x.is_finite()));
        sim.set_command(&u).unwrap();
        sim.step(0.0).unwrap();
    }
    sim.state(&mut q, &mut qd).unwrap();
    let q_latched = q;
    let speed_at_latch = qd.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for k in 0..300 {
        sim.state(&mut q, &mut qd).unwrap();
        let e = f.step(&q, &qd, &Nominal::Hold, None, &mut u).err().unwrap();
        assert_eq!(e.status, sys::SEMSAFE_ERR_PROTECTIVE_STOP, "step {k}: {}", e.message);
        assert_eq!(f.diagnostics().braking, 1);
        sim.set_command(&u).unwrap();
        sim.step(0.0).unwrap();
    }
    sim.state(&mut q, &mut qd).unwrap();
    let speed = qd.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let drift = q.iter().zip(q_latched.iter()).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    println!("rust protective stop: plant speed {speed_at_fault:.3} rad/s at the fault, {speed_at_latch:.4} after 80 ms of NaN states, {speed:.2e} 0.6 s later; drift {drift:.4} rad");
    assert!(speed_at_fault > 0.3, "the plant should still move when the fault starts");
    assert!(speed_at_latch < 0.1 * speed_at_fault, "the rejected steps did not brake the plant: {speed_at_latch} rad/s");
    assert!(speed < 1e-3, "the plant did not come to rest: {speed} rad/s");
    assert!(drift < 0.05, "the arm moved {drift} rad while stopped");
    f.reset_protective_stop().unwrap();
    sim.state(&mut q, &mut qd).unwrap();
    f.step(&q, &qd, &Nominal::Hold, None, &mut u).unwrap();
    let d = f.diagnostics();
    assert_eq!((d.protective_stop, d.consecutive_rejections, d.braking), (0, 0, 0));
}

// --- scene API (mirrors test_scene_bad_input / test_scene_closed_loop of tests/capi/capi_c_test.c)

fn cup() -> Vec<[f64; 3]> {
    (0..8).map(|i| [if i & 1 != 0 { 0.045 } else { -0.045 }, if i & 2 != 0 { 0.045 } else { -0.045 }, if i & 4 != 0 { 0.075 } else { -0.075 }]).collect()
}

fn plain_scene() -> (Vec<SceneObject>, Vec<Grasp>, Vec<Rule>) {
    let laptop = SceneObject::new("laptop", [0.6, 0.3, 0.01], Shape::Box([0.33, 0.23, 0.02]), sys::SEMSAFE_ATTR_ELECTRONIC);
    let mut c = SceneObject::new("cup", [0.0; 3], Shape::Vertices(cup()), sys::SEMSAFE_ATTR_LIQUID | sys::SEMSAFE_ATTR_CONTAINER);
    c.mass_kg = 0.3;
    let g = Grasp { arm: 0, object: 1, position: [0.0, 0.0, 0.1], rotation: IDENTITY };
    let r = Rule { kind: sys::SEMSAFE_RULE_NOT_ABOVE, subject_kind: sys::SEMSAFE_SUBJECT_HELD_OBJECT, arm: 0, object: 0, margin_m: 0.05, ..Default::default() };
    (vec![laptop, c], vec![g], vec![r])
}

#[test]
fn scene_bad_input_is_rejected_and_never_published() {
    let cell = Cell::load(format!("{}/cells/dual_ur.json", models())).unwrap();
    let scene_json = std::fs::read_to_string(format!("{}/scenes/table4_electronics.json", models())).unwrap();
    let rules_json = std::fs::read_to_string(format!("{}/scenes/rules_example.json", models())).unwrap();
    let mut settings = default_scene_settings();
    settings.max_objects = 0;
    assert_eq!(Scene::new(&cell, Some(&settings)).err().unwrap().status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    settings.max_objects = 4;
    let mut s = Scene::new(&cell, Some(&settings)).unwrap();
    assert_eq!(s.set_json("{\"format\": \"semsafe.scene/1\", \"objects\": [", None, 0.0).err().unwrap().status, sys::SEMSAFE_ERR_PARSE);
    let e = s.set_json(&scene_json.replacen("\"electronic\"", "\"electrick\"", 1), None, 0.0).err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_PARSE);
    assert!(e.message.contains("$.objects[0].attributes"), "{}", e.message);
    assert_eq!(s.set_json(&scene_json, Some(&rules_json.replace("\"keep_upright\"", "\"keep_upwrong\"")), 0.0).err().unwrap().status, sys::SEMSAFE_ERR_PARSE);
    assert_eq!(s.set_json(&scene_json, None, f64::NAN).err().unwrap().status, sys::SEMSAFE_ERR_NOT_FINITE);
    let (mut o, mut g, mut r) = plain_scene();
    o[0].position[1] = f64::NAN;
    let e = s.set(&o, &g, &r, 0.0).err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_NOT_FINITE);
    assert!(e.message.contains("objects[0].position"), "{}", e.message);
    o[0].position[1] = 0.3;
    r[0].kind = 9;
    assert_eq!(s.set(&o, &g, &r, 0.0).err().unwrap().status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    r[0].kind = sys::SEMSAFE_RULE_NOT_ABOVE;
    r[0].margin_m = 3.0;
    assert_eq!(s.set(&o, &g, &r, 0.0).err().unwrap().status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    r[0].margin_m = 0.05;
    g[0].object = 7;
    assert_eq!(s.set(&o, &g, &r, 0.0).err().unwrap().status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    g[0].object = 1;
    for id in ["a", "b", "c"] {
        o.push(SceneObject::new(id, [0.0; 3], Shape::Box([0.1; 3]), 0));
    }
    let e = s.set(&o, &g, &r, 0.0).err().unwrap();
    assert_eq!(e.status, sys::SEMSAFE_ERR_CAPACITY);
    assert_eq!(s.published_count(), 0);
    s.set_json(&scene_json, Some(&rules_json), 0.0).unwrap();
    assert_eq!(s.published_count(), 1);
    assert!(s.rule_names().iter().any(|n| n == "not_above(ur5e.held_object, laptop)"), "{:?}", s.rule_names());
    // one reader per scene
    let mut f1 = Filter::new(&cell, Level::Velocity, None, &Environment::default()).unwrap();
    let mut f2 = Filter::new(&cell, Level::Velocity, None, &Environment::default()).unwrap();
    f1.attach_scene(Some(&s), None).unwrap();
    assert_eq!(f2.attach_scene(Some(&s), None).err().unwrap().status, sys::SEMSAFE_ERR_WRONG_STATE);
    let mut pol = default_stale_policy();
    pol.speed_scale = 0.0;
    f1.attach_scene(None, None).unwrap();
    assert_eq!(f2.attach_scene(Some(&s), Some(&pol)).err().unwrap().status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    f2.attach_scene(Some(&s), None).unwrap();
    drop(s); // the filter keeps the scene handle alive while attached
    let mut u = [0.0; 12];
    f2.step(&HOME, &[0.0; 12], &Nominal::Hold, None, &mut u).unwrap();
    let d = f2.diagnostics();
    assert!(d.scene_attached == 1 && d.scene_sequence == 1 && d.semantic_rows > 0);
}

#[test]
fn scene_keeps_the_cup_off_the_laptop() {
    let cell = Cell::load(format!("{}/cells/dual_ur.json", models())).unwrap();
    let run = |with_scene: bool| -> (f64, f64) {
        let mut settings = default_scene_settings();
        settings.builtin_rules = 0;
        settings.max_age_s = 1e6;
        let mut s = Scene::new(&cell, Some(&settings)).unwrap();
        let (o, g, r) = plain_scene();
        s.set(&o, &g, &r, 0.0).unwrap();
        let mut f = Filter::new(&cell, Level::Velocity, None, &Environment::default()).unwrap();
        if with_scene {
            f.attach_scene(Some(&s), None).unwrap();
        }
        let mut sim = Simulator::new(&cell, Actuation::Velocity, true).unwrap();
        let mut q0 = HOME;
        q0[0] = std::f64::consts::PI - 0.15; // the UR5e faces +x: the cup starts just outside the inflated footprint
        sim.set_state(&q0, &[0.0; 12]).unwrap();
        let (_, r0) = sim.tcp_pose(0).unwrap();
        let (p1, r1) = sim.tcp_pose(1).unwrap();
        let targets = [target([0.6, 0.3, 0.2], r0), target(p1, r1)];
        let (lo, hi) = ([0.6 - 0.165 - 0.05, 0.3 - 0.115 - 0.05], [0.6 + 0.165 + 0.05, 0.3 + 0.115 + 0.05]);
        let (mut q, mut qd, mut u) = ([0.0; 12], [0.0; 12], [0.0; 12]);
        let (mut deepest, mut min_h) = (-1e9f64, f64::INFINITY);
        for _ in 0..1500 {
            sim.state(&mut q, &mut qd).unwrap();
            f.step(&q, &qd, &Nominal::Targets(&targets), None, &mut u).unwrap();
            min_h = min_h.min(f.diagnostics().h_min[3]);
            sim.set_command(&u).unwrap();
            sim.step(0.0).unwrap();
            let (p, r) = sim.tcp_pose(0).unwrap();
            let c = [p[0] + r[2] * 0.1, p[1] + r[5] * 0.1];
            let depth = (c[0] - lo[0]).min(hi[0] - c[0]).min(c[1] - lo[1]).min(hi[1] - c[1]);
            deepest = deepest.max(depth);
        }
        (deepest, min_h)
    };
    let (free, _) = run(false);
    let (kept, min_h) = run(true);
    println!("rust cup over laptop: depth without scene {free:.3} m, with scene {kept:.3} m, min h C_sem {min_h:.2e}");
    assert!(free > 0.05, "{free}");
    assert!(kept < 0.0, "{kept}");
    assert!(min_h >= -1e-6 && min_h < 0.05);
}

#[test]
fn gravity_compensation_holds_the_cell() {
    let cell = Cell::load(format!("{}/cells/dual_ur.json", models())).unwrap();
    let mut f = Filter::new(&cell, Level::Torque, None, &Environment::default()).unwrap();
    let mut drift = [0.0f64; 2];
    for (k, compensate) in [true, false].into_iter().enumerate() {
        let mut sim = Simulator::new(&cell, Actuation::Torque, false).unwrap();
        sim.set_state(&HOME, &[0.0; 12]).unwrap();
        let (mut q, mut qd, mut g) = ([0.0; 12], [0.0; 12], [0.0; 12]);
        for _ in 0..50 {
            sim.state(&mut q, &mut qd).unwrap();
            if compensate {
                f.gravity(&q, &mut g).unwrap();
            }
            sim.set_command(&g).unwrap();
            sim.step(0.0).unwrap();
        }
        sim.state(&mut q, &mut qd).unwrap();
        drift[k] = q.iter().zip(HOME.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    }
    assert!(drift[0] < 1e-6 && drift[1] > 1e-2, "{drift:?}");
    let mut s = f.settings();
    s.max_rows = 100;
    assert_eq!(f.update_settings(&s).err().unwrap().status, sys::SEMSAFE_ERR_INVALID_ARGUMENT);
    let mut g = [0.0; 11];
    assert_eq!(f.gravity(&HOME, &mut g).err().unwrap().status, sys::SEMSAFE_ERR_SIZE_MISMATCH);
}

/// Mirrors test_scene_safety_limits (tests/capi/capi_c_test.c): plain-struct limits == the same
/// "safety_limits" JSON (bit-identical commands); the speed box |v_i| ≤ v/√3 holds on the
/// simulator and binds; trigger planes switch to the reduced set; bad fields are rejected.
#[test]
fn safety_limits_plain_equal_json_and_hold_on_the_simulator() {
    let cell = Cell::load(format!("{}/cells/dual_ur.json", models())).unwrap();
    let mut settings = default_scene_settings();
    settings.builtin_rules = 0;
    settings.max_age_s = 1e6;
    let mut a = Scene::new(&cell, Some(&settings)).unwrap();
    let mut b = Scene::new(&cell, Some(&settings)).unwrap();
    let mut lim = SafetyLimits::default();
    lim.normal.tcp_speed_mps = 0.25;
    lim.reduced.tcp_speed_mps = 0.1;
    a.set_with_limits(&[], &[], &[], Some(&lim), 0.0).unwrap();
    b.set_json(
        r#"{"format": "semsafe.scene/1", "arms": ["ur5e", "ur10e"], "objects": []}"#,
        Some(r#"{"format": "semsafe.rules/1", "rules": [], "safety_limits": {"normal": {"tcp_speed_mps": 0.25}, "reduced": {"tcp_speed_mps": 0.1}}}"#),
        0.0,
    )
    .unwrap();
    let run = |scenes: Option<(&Scene, &Scene)>, reduced: bool| -> (f64, f64) {
        let mut fa = Filter::new(&cell, Level::Velocity, None, &Environment::default()).unwrap();
        let mut fb = Filter::new(&cell, Level::Velocity, None, &Environment::default()).unwrap();
        if let Some((sa, sb)) = scenes {
            fa.attach_scene(Some(sa), None).unwrap();
            fb.attach_scene(Some(sb), None).unwrap();
        }
        fa.set_reduced_mode(reduced);
        fb.set_reduced_mode(reduced);
        let mut sim = Simulator::new(&cell, Actuation::Velocity, true).unwrap();
        sim.set_state(&HOME, &[0.0; 12]).unwrap();
        let (p0, r0) = sim.tcp_pose(0).unwrap();
        let (p1, r1) = sim.tcp_pose(1).unwrap();
        let targets = [target([p0[0], p0[1] + 0.35, p0[2] + 0.1], r0), target(p1, r1)];
        let (mut q, mut qd, mut ua, mut ub) = ([0.0; 12], [0.0; 12], [0.0; 12], [0.0; 12]);
        let (mut diff, mut axis, mut prev) = (0.0f64, 0.0f64, p0);
        for _ in 0..600 {
            sim.state(&mut q, &mut qd).unwrap();
            fa.step(&q, &qd, &Nominal::Targets(&targets), None, &mut ua).unwrap();
            fb.step(&q, &qd, &Nominal::Targets(&targets), None, &mut ub).unwrap();
            diff = ua.iter().zip(ub.iter()).map(|(x, y)| (x - y).abs()).fold(diff, f64::max);
            sim.set_command(&ua).unwrap();
            sim.step(0.0).unwrap();
            let (p, _) = sim.tcp_pose(0).unwrap();
            axis = (0..3).map(|i| (p[i] - prev[i]).abs() / 0.002).fold(axis, f64::max);
            prev = p;
        }
        (diff, axis)
    };
    let s3 = 1.0 / 3f64.sqrt();
    let (_, free) = run(None, false);
    assert!(free > 0.25 * s3 * 1.5, "{free}");
    for (reduced, v) in [(false, 0.25), (true, 0.1)] {
        let (diff, axis) = run(Some((&a, &b)), reduced);
        println!("rust safety limits (reduced {reduced}): max |u_struct - u_json| {diff:e}, largest TCP velocity component {axis:.4} m/s");
        assert_eq!(diff, 0.0);
        assert!(axis <= v * s3 * 1.02 && axis > v * s3 * 0.95, "{axis}");
    }
    let mut f = Filter::new(&cell, Level::Velocity, None, &Environment::default()).unwrap();
    f.attach_scene(Some(&a), None).unwrap();
    let mut u = [0.0; 12];
    for (offset, expect) in [(-20.0, 1), (20.0, 0)] {
        let mut l = lim.clone();
        l.triggers.push(TriggerPlane { normal: [0.0, 0.0, 2.0], offset, arm_mask: 1, name: Some("z".into()) });
        a.set_with_limits(&[], &[], &[], Some(&l), 0.0).unwrap();
        f.step(&HOME, &[0.0; 12], &Nominal::Hold, None, &mut u).unwrap();
        assert_eq!(f.diagnostics().reduced_mode, expect);
        assert_eq!(f.diagnostics().semantic_rows_dropped, 0);
    }
    let n = a.published_count();
    let plane = TriggerPlane { normal: [1.0, 0.0, 0.0], offset: 0.0, arm_mask: sys::SEMSAFE_ALL_ARMS, name: None };
    let mut bad: Vec<(SafetyLimits, i32)> = Vec::new();
    let mut l = SafetyLimits::default();
    l.normal.tcp_speed_mps = f64::NAN;
    bad.push((l, sys::SEMSAFE_ERR_NOT_FINITE));
    let mut l = SafetyLimits::default();
    l.reduced.elbow_speed_mps = -1.0;
    bad.push((l, sys::SEMSAFE_ERR_INVALID_ARGUMENT));
    let mut l = SafetyLimits::default();
    l.triggers = vec![TriggerPlane { arm_mask: 0, ..plane.clone() }];
    bad.push((l, sys::SEMSAFE_ERR_INVALID_ARGUMENT));
    let mut l = SafetyLimits::default();
    l.triggers = vec![plane.clone(); 9];
    bad.push((l, sys::SEMSAFE_ERR_CAPACITY));
    for (l, status) in bad {
        let e = a.set_with_limits(&[], &[], &[], Some(&l), 0.0).err().expect("must be rejected");
        assert_eq!(e.status, status, "{}", e.message);
        assert!(e.message.contains("safety_limits"), "{}", e.message);
    }
    assert_eq!(a.published_count(), n);
}
