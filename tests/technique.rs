//! The flutter kick's technique aims as design constraints
//! (`rehab.technique: "taught"`, src/rehab/aims.rs): the healthy leg of
//! rehab_knee at a low thrust target, solved on its own, meets every aim on
//! its mesh (hip back within the neutral band at the hip's turning point,
//! knee flexion under the aim's ceiling, the knee's arc within the hip's),
//! where the free kick of the same target bends the knee through more
//! degrees than the hip moves.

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

/// Solve the healthy leg of rehab_knee at `thrust` (both legs) with
/// `technique`; its node angles and mean thrust.
fn healthy_leg(technique: Technique, thrust: f64) -> (NodeAngles, f64) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/rehab_knee.json");
    let p = load(&file).unwrap();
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
