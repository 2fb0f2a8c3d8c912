// Mirrors tests/capi through the safe wrapper: bad input → Err with status and message, the
// previous safe command kept, and the closed loop (each TCP driven into the other arm) with h ≥ 0.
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
