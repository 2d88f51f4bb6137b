//! The flutter kick's technique aims as design constraints
//! (`rehab.technique: "taught"`, src/rehab/aims.rs): the healthy leg of
//! rehab_knee at a low thrust target, solved on its own, meets every aim on
//! its mesh (hip back within the neutral band at the hip's turning point,
//! knee flexion under the aim's ceiling, the knee's arc within the hip's),
//! where the free kick of the same target bends the knee through more
//! degrees than the hip moves.

mod common;

use std::path::Path;
use swimleg::clinic::Role;
use swimleg::rehab::problem::four_segment_ocp;
use swimleg::spec::problem::load;
use swimleg::spec::rehab::{setup, Technique};
use swimleg::sqp::{self, SqpStatus};
use swimleg::transcription::{transcribe, var, PHI};

/// Hip and knee flexion (deg) at each mesh node of a solution.
struct NodeAngles {
    hip: Vec<f64>,
    knee: Vec<f64>,
}

impl NodeAngles {
    fn arc(v: &[f64]) -> f64 {
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    }
}

/// Solve the healthy leg of rehab_knee's free 1.6 Hz kick
/// (`common::free_knee_kick`) at `thrust` (both legs) with `technique`; its
/// node angles and mean thrust.
fn healthy_leg(technique: Technique, thrust: f64) -> (NodeAngles, f64) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/rehab_knee.json");
    let (p, _) = common::parse(&common::free_knee_kick().to_string(), "rehab_knee.json");
    let mut s = setup(&p, &file).unwrap();
    s.spec.technique = technique;
    s.spec.target_thrust = thrust;
    s.spec.intervals = 30;
    let ocp = four_segment_ocp(&s.spec, &s.plan, Role::Healthy, &[[0.0; 2]; 4]);
    let t = transcribe(&ocp, s.chain.clone());
    let r = sqp::solve(&t.nlp, t.x0.clone(), &t.settings);
    assert_eq!(
        r.status,
        SqpStatus::Converged,
        "{:?}: {}",
        technique,
        r.message
    );
    let pelvis = s.chain.pelvis_angle;
    let nodes: Vec<usize> = (0..t.nlp.num_points())
        .filter(|&q| t.nlp.is_node[q])
        .collect();
    let phi = |q: usize, i: usize| r.x[var(q, PHI, i)];
    let angles = NodeAngles {
        hip: nodes
            .iter()
            .map(|&q| (phi(q, 0) - pelvis).to_degrees())
            .collect(),
        knee: nodes
            .iter()
            .map(|&q| -(phi(q, 1) - phi(q, 0)).to_degrees())
            .collect(),
    };
    (angles, t.nlp.mean_thrust(&r.x))
}

#[test]
fn a_taught_kick_meets_every_aim_on_its_mesh_where_the_free_kick_does_not() {
    // the aims' thresholds (data/kick_aims.csv) less the 2 deg margin
    let (margin, neutral, knee_peak) = (2.0, 5.0, 60.0);
    let tol = 1e-6;
    let (taught, thrust) = healthy_leg(Technique::Taught, 0.5);
    assert!(thrust >= 0.25 - 1e-6, "thrust {thrust}");
    assert!(
        taught.hip[0].abs() <= neutral - margin + tol,
        "hip {:?}",
        taught.hip
    );
    let most = taught.knee.iter().cloned().fold(f64::MIN, f64::max);
    assert!(most <= knee_peak - margin + tol, "knee {:?}", taught.knee);
    let (hip_arc, knee_arc) = (NodeAngles::arc(&taught.hip), NodeAngles::arc(&taught.knee));
    assert!(
        knee_arc <= hip_arc - margin + tol,
        "knee arc {knee_arc} hip arc {hip_arc}"
    );
    let (free, _) = healthy_leg(Technique::Free, 0.5);
    let (hip_arc, knee_arc) = (NodeAngles::arc(&free.hip), NodeAngles::arc(&free.knee));
    assert!(
        knee_arc > hip_arc,
        "free: knee arc {knee_arc} hip arc {hip_arc}"
    );
}

/// rehab_knee as a taught kick at 1 Hz sized by a 15 deg hip arc with no
/// thrust asked, 10 Monte Carlo samples.
fn sized_taught_knee() -> swimleg::spec::rehab::RehabSetup {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/rehab_knee.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let r = &mut v["rehab"];
    r["technique"] = "taught".into();
    r["target_thrust"] = 0.0.into();
    r["kick"]["frequency"] = 1.0.into();
    r["kick"]["hip_arc"] = 15.0.into();
    r["uncertainty"]["samples"] = 10.into();
    let dir = tempdir("sized");
    let path = dir.join("rehab_knee_taught.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let p = load(&path).unwrap();
    setup(&p, &path).unwrap()
}

fn tempdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("swimleg_technique_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_sized_taught_kick_is_prescribed_with_every_aim_met_on_its_replay() {
    use swimleg::clinic::technique::{check, Arcs};
    let s = sized_taught_knee();
    let leg = swimleg::rehab::run::design_four_segment(&s, Role::Healthy, &|_| {})
        .unwrap()
        .report;
    let p = &leg.prescribed;
    assert_eq!(p.status, SqpStatus::Converged, "{}", p.message);
    let arcs = Arcs {
        hip: p.joints[0].nominal_deg,
        knee: p.joints[1].nominal_deg,
    };
    assert!(arcs.hip[1] - arcs.hip[0] >= 15.0, "hip {:?}", arcs.hip);
    for c in check(&arcs, false) {
        assert!(c.met, "{}: {}", c.key, c.kick);
    }
}

/// A taught leg's problem written back (`optimize.angle_rows`) reads in with
/// the same rows, so a leg's problem.json runs on its own.
#[test]
fn a_taught_legs_rows_survive_the_written_back_problem() {
    use swimleg::spec::ocp::OcpSpec;
    let s = sized_taught_knee();
    let ocp = four_segment_ocp(&s.spec, &s.plan, Role::Operated, &[[0.0; 2]; 4]);
    assert!(!ocp.angle_rows.is_empty());
    let spec = OcpSpec::from_problem(&ocp).expect("a written-back problem");
    let text = serde_json::to_string(&spec).unwrap();
    let back: OcpSpec = serde_json::from_str(&text).unwrap();
    let file = Path::new("problem.json");
    let again = back.problem(file, &s.chain).unwrap();
    assert_eq!(again.angle_rows, ocp.angle_rows);
}
