//! A rehab run: both legs designed in parallel (each independent of the
//! other) and the report of what was found. The four-segment run designs
//! the operated and the healthy leg; the amputee run the amputated leg at
//! its own segment count beside the intact one.

use super::design::{design_leg, DesignedLeg, Say};
use super::legs::{FourSegmentLeg, FourSegmentRound};
use super::problem::AmputatedLeg;
use super::record::{AmputeeRecord, LegRecord, RehabReport};
use super::strength::{operated_bounds, split, LegLoad, StrengthDesign};
use super::trace::PrescribedReplay;
use super::verdict::LegReport;
use super::RehabError;
use crate::clinic::Role;
use crate::model::NSEG;
use crate::spec::amputee::AmputeeSetup;
use crate::spec::rehab::RehabSetup;

/// A designed four-segment leg.
pub type IntactLeg = DesignedLeg<NSEG, FourSegmentRound>;

/// A finished four-segment rehab run.
pub struct RehabOutcome {
    /// The rehab section of solution.json.
    pub report: RehabReport,
    /// The operated leg, then the healthy one.
    pub legs: [IntactLeg; 2],
    /// How the operated leg was designed to its strength.
    pub strength: StrengthDesign,
}

/// Design one four-segment leg of a rehab problem.
pub fn design_four_segment(
    setup: &RehabSetup,
    role: Role,
    say: Say,
) -> Result<IntactLeg, RehabError> {
    design_leg::<NSEG, { 2 * NSEG + 3 }, _>(&FourSegmentLeg::new(setup, role), say)
}

/// Design both legs of a four-segment rehab problem: the healthy leg
/// first, for its share of the thrust; then the operated leg for the rest,
/// each joint and direction within its sourced fraction of the healthy
/// side's strength for the patient's body where it is tabled, else of the
/// healthy leg's designed peak torque (`rehab::strength`). The legs run one after
/// the other (the second needs the first); the Monte Carlo of each runs in
/// parallel.
pub fn run(setup: &RehabSetup, say: Say) -> Result<RehabOutcome, RehabError> {
    let (spec, plan) = (&setup.spec, &setup.plan);
    let table = crate::clinic::strength::at(&plan.protocol.id, plan.week);
    let split_fraction = crate::clinic::strength::smallest(&table);
    let targets = split(spec.target_thrust, split_fraction);
    let hip_arc = spec.kick.hip_arc;
    let healthy_load = LegLoad {
        thrust: targets[1],
        torque: None,
        hip_arc,
    };
    let healthy = design_leg::<NSEG, { 2 * NSEG + 3 }, _>(
        &FourSegmentLeg::new(setup, Role::Healthy).with_load(healthy_load),
        say,
    )?;
    let law = healthy
        .report
        .prescribed
        .cosine
        .clone()
        .ok_or(RehabError::NoPrescribedLaw(Role::Healthy))?;
    let (torque, bounds) = operated_bounds(
        &table,
        &law,
        &setup.body,
        &spec.intensity.peak_torque,
        spec.intervals,
    );
    let load = LegLoad {
        thrust: targets[0],
        torque: Some(torque),
        hip_arc: hip_arc.map(|a| a * split_fraction),
    };
    let operated = design_leg::<NSEG, { 2 * NSEG + 3 }, _>(
        &FourSegmentLeg::new(setup, Role::Operated).with_load(load),
        say,
    )?;
    let strength = StrengthDesign {
        split_fraction,
        thrust_target_n: targets,
        bounds,
    };
    let legs = [operated, healthy];
    let report = RehabReport::new(setup, legs.iter().map(|l| l.report.clone()).collect())
        .with_strength(strength.clone());
    Ok(RehabOutcome {
        report,
        legs,
        strength,
    })
}

/// The amputated leg designed: its report, its schedules' records and its
/// prescribed schedule replayed for the report.
pub struct AmputatedOutcome {
    /// The leg's verdict and both schedules' reports.
    pub report: LegReport,
    /// The prescribed schedule's record, then the reference's.
    pub records: [LegRecord; 2],
    /// The prescribed schedule as the report shows it.
    pub replay: PrescribedReplay,
}

/// A finished amputee rehab run.
pub struct AmputeeOutcome {
    /// The rehab section of solution.json.
    pub report: RehabReport,
    /// The amputated leg.
    pub amputated: AmputatedOutcome,
    /// The intact leg.
    pub intact: IntactLeg,
    /// The amputated leg's own record.
    pub record: AmputeeRecord,
}

/// Design the amputated and the intact leg of an amputee rehab problem.
pub fn run_amputee(a: &AmputeeSetup, say: Say) -> Result<AmputeeOutcome, RehabError> {
    let (amputated, intact) = rayon::join(
        || match a.leg.len() {
            1 => amputated::<1, 5>(a, say),
            2 => amputated::<2, 7>(a, say),
            3 => amputated::<3, 9>(a, say),
            _ => amputated::<4, 11>(a, say),
        },
        || design_four_segment(&a.rehab, Role::Healthy, say),
    );
    let (amputated, intact) = (amputated?, intact?);
    let report = RehabReport::new(
        &a.rehab,
        vec![amputated.report.clone(), intact.report.clone()],
    );
    Ok(AmputeeOutcome {
        report,
        amputated,
        intact,
        record: AmputeeRecord::new(a),
    })
}

/// Design the amputated leg at its segment count `N` (`D = 2 N + 3`).
fn amputated<const N: usize, const D: usize>(
    a: &AmputeeSetup,
    say: Say,
) -> Result<AmputatedOutcome, RehabError> {
    let leg = AmputatedLeg::<N, D>::new(a);
    let d = design_leg::<N, D, _>(&leg, say)?;
    let records = [
        LegRecord::of(&leg, &d.prescribed),
        LegRecord::of(&leg, &d.reference),
    ];
    let replay = prescribed_replay(&d.report, d.prescribed.replay)?;
    Ok(AmputatedOutcome {
        report: d.report,
        records,
        replay,
    })
}

/// A leg's prescribed schedule as the report shows it, or why it has none.
pub fn prescribed_replay(
    leg: &LegReport,
    replay: Option<PrescribedReplay>,
) -> Result<PrescribedReplay, RehabError> {
    replay.ok_or(RehabError::NoPrescribedLaw(leg.role))
}
