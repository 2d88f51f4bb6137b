//! The clinician's figures of a rehab run: joint angles in clinical degrees
//! with the limit bands and the Monte Carlo envelope, joint torques in N m,
//! and the kick as stick figures in the pool.

use super::trace::{Envelope, Trace, CLINICAL_NAMES};
use crate::model::NSEG;
use crate::plot::{self, Band, EnvelopePanel, KickLeg, Panel, PlotError, Series};
use crate::rehab::protocol::ClinicalLimits;
use std::path::Path;

/// One leg as the figures show it.
pub struct FigureLeg<'a> {
    /// Legend name, e.g. "operated (right)".
    pub name: String,
    /// The prescribed schedule replayed on the nominal leg.
    pub trace: &'a Trace,
    /// Its Monte Carlo envelope.
    pub envelope: &'a Envelope,
    /// Clinical limits (deg).
    pub allowed: ClinicalLimits,
    /// Margin inside them (deg).
    pub margin_deg: f64,
}

/// A clinical range of joint `j` (deg), if limited.
fn range(l: &ClinicalLimits, j: usize) -> Option<[f64; 2]> {
    l.get(j)
}

/// joint_angles.svg: one panel per joint, both legs on the same axes, each
/// with its envelope; the operated leg's limits (and inside them the
/// margin) and the healthy leg's limits as bands.
pub fn angles(path: &Path, title: &str, legs: &[FigureLeg]) -> Result<(), PlotError> {
    let names: Vec<[String; 4]> = legs
        .iter()
        .map(|l| {
            [
                format!("{}: nominal", l.name),
                format!(
                    "{}: Monte Carlo min-max ({} legs)",
                    l.name, l.envelope.samples
                ),
                format!("{}: allowed", l.name),
                format!("{}: allowed less {:.1} deg margin", l.name, l.margin_deg),
            ]
        })
        .collect();
    let titles: Vec<String> = CLINICAL_NAMES
        .iter()
        .map(|n| {
            let mut s = n.to_string();
            s[..1].make_ascii_uppercase();
            s
        })
        .collect();
    let panels: Vec<EnvelopePanel> = (0..NSEG)
        .map(|j| {
            let (mut bands, mut limit_lines) = (Vec::new(), Vec::new());
            for (k, l) in legs.iter().enumerate() {
                if let Some([lo, hi]) = range(&l.allowed, j) {
                    let allowed = Band {
                        name: &names[k][2],
                        lower: lo,
                        upper: hi,
                    };
                    if k == 0 {
                        bands.push(allowed);
                        bands.push(Band {
                            name: &names[k][3],
                            lower: lo + l.margin_deg,
                            upper: hi - l.margin_deg,
                        });
                    } else {
                        limit_lines.push(allowed);
                    }
                }
            }
            EnvelopePanel {
                panel: Panel {
                    title: &titles[j],
                    y_label: if j == 2 {
                        "angle (deg; - = plantarflexion)"
                    } else {
                        "angle (deg)"
                    },
                    series: legs
                        .iter()
                        .zip(&names)
                        .map(|(l, n)| Series {
                            name: &n[0],
                            x: &l.trace.t,
                            y: &l.trace.clinical[j],
                        })
                        .collect(),
                    bands,
                },
                envelopes: legs
                    .iter()
                    .zip(&names)
                    .map(|(l, n)| plot::Envelope {
                        name: &n[1],
                        x: &l.envelope.t,
                        lower: &l.envelope.lower[j],
                        upper: &l.envelope.upper[j],
                    })
                    .collect(),
                limit_lines,
            }
        })
        .collect();
    plot::envelope_panel_plot(path, title, "time (s)", &panels)
}

/// torques.svg: the hip flexion and knee extension torques of both legs
/// (N m); the passive ankle and toes carry no muscle torque and are left out
/// when both legs keep them at zero.
pub fn torques(path: &Path, title: &str, legs: &[FigureLeg]) -> Result<(), PlotError> {
    let titles = [
        "Hip: flexion torque (+) / extension torque (-)",
        "Knee: extension torque (+) / flexion torque (-)",
        "Ankle: dorsiflexion torque (+) / plantarflexion torque (-)",
        "Toes: extension torque (+) / flexion torque (-)",
    ];
    let names: Vec<String> = legs.iter().map(|l| l.name.clone()).collect();
    let panels: Vec<Panel> = (0..NSEG)
        .filter(|&j| {
            legs.iter()
                .any(|l| l.trace.torque[j].iter().any(|v| v.abs() > 1e-9))
        })
        .map(|j| Panel {
            title: titles[j],
            y_label: "torque (N m)",
            series: legs
                .iter()
                .zip(&names)
                .map(|(l, n)| Series {
                    name: n,
                    x: &l.trace.t,
                    y: &l.trace.torque[j],
                })
                .collect(),
            bands: vec![],
        })
        .collect();
    plot::panel_plot(path, title, "time (s)", &panels)
}

/// kick.svg: each leg's last replayed cycle as nine overlaid stick figures
/// and the toe path, height up (`up` is +1 when the model's `y` points up,
/// -1 in the supine frame where it points to the floor).
pub fn kick(
    path: &Path,
    title: &str,
    legs: &[FigureLeg],
    period: f64,
    up: f64,
) -> Result<(), PlotError> {
    let views: Vec<KickLeg> = legs
        .iter()
        .map(|l| {
            let t = &l.trace.t;
            let t_end = t.last().copied().unwrap_or(0.0);
            let first = t
                .iter()
                .position(|&s| s >= t_end - period - 1e-9)
                .unwrap_or(0);
            let last = t.len().saturating_sub(1);
            let flip =
                |p: &Vec<(f64, f64)>| p.iter().map(|&(x, y)| (x, up * y)).collect::<Vec<_>>();
            let frames = (0..9)
                .map(|k| flip(&l.trace.joints[first + k * (last - first) / 8]))
                .collect();
            let toe_path = l.trace.joints[first..=last]
                .iter()
                .filter_map(|p| p.last().map(|&(x, y)| (x, up * y)))
                .collect();
            KickLeg {
                name: &l.name,
                frames,
                toe_path,
            }
        })
        .collect();
    plot::kick_figure(path, title, &views)
}
