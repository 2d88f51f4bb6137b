//! The programme over the weeks: one row per week (the load, allowed
//! ranges, prescribed arcs, torques, power, thrust, verdict) as programme.md
//! and a printable programme.html with the load figure.

use super::html::esc;
use super::ReportError;
use crate::clinic::protocol::{ClinicalLimits, MOTIONS};
use crate::plot::{self, Panel, Series};
use serde::Serialize;
use std::path::Path;

/// One week of a programme.
#[derive(Debug, Clone, Serialize)]
pub struct WeekRow {
    /// Weeks since surgery.
    pub week: f64,
    /// Its folder (relative to the programme's).
    pub folder: String,
    /// Where the stage's limits come from (or how the week relates to the protocol).
    pub stage: String,
    /// The operated leg's allowed ranges (clinical deg; surgeon's and anatomical included).
    pub allowed: ClinicalLimits,
    /// Prescribed arcs of the operated leg (deg): hip flexion, knee flexion, ankle dorsiflexion.
    pub arcs_deg: [[f64; 2]; 3],
    /// Toe tip excursion of the operated leg (cm).
    pub toe_excursion_cm: f64,
    /// Peak hip and knee torque of the operated leg (N m).
    pub peak_torque_nm: [f64; 2],
    /// Mean power of the operated leg (W).
    pub mean_power_w: f64,
    /// The week's prescribed load: both legs' thrust target (N).
    pub target_thrust_n: f64,
    /// For a kick at the wall sized by its hip arc, the week's load instead:
    /// the healthy leg's hip arc asked (deg; the operated leg's is its
    /// strength fraction of it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hip_arc_deg: Option<f64>,
    /// Where the week's load comes from, in words.
    pub load: String,
    /// Both legs' thrust (N).
    pub thrust_n: f64,
    /// The verdict's headline.
    pub verdict: String,
    /// SAFE.
    pub safe: bool,
    /// Why not.
    pub reasons: Vec<String>,
}

/// "0 to 110" or "-".
fn range(r: Option<[f64; 2]>) -> String {
    r.map_or("-".into(), |[a, b]| format!("{a:.0} to {b:.0}"))
}

/// The table's cells of one row.
fn cells(r: &WeekRow) -> [String; 10] {
    let a = |i: usize| format!("{:.0} to {:.0}", r.arcs_deg[i][0], r.arcs_deg[i][1]);
    [
        format!("{}", r.week),
        match r.hip_arc_deg {
            Some(a) => format!("{a:.1}"),
            None => format!("{:.1}", r.target_thrust_n),
        },
        format!(
            "hip {}, knee {}, ankle {}",
            range(r.allowed.get(0)),
            range(r.allowed.get(1)),
            range(r.allowed.get(2))
        ),
        a(0),
        a(1),
        a(2),
        format!("{:.1} / {:.1}", r.peak_torque_nm[0], r.peak_torque_nm[1]),
        format!("{:.1}", r.mean_power_w),
        format!("{:.2}", r.thrust_n),
        r.verdict.clone(),
    ]
}

/// Column heads of the programme table; the load's is [`load_head`].
const HEADS: [&str; 10] = [
    "week",
    "load: thrust target, both legs (N)",
    "allowed, operated leg (deg)",
    "hip flexion arc (deg)",
    "knee flexion arc (deg)",
    "ankle dorsiflexion arc (deg)",
    "peak torque hip / knee (N m)",
    "mean power per leg (W)",
    "thrust, both legs (N)",
    "verdict",
];

/// The load column's head of a kick sized by its hip arc.
const SIZED_LOAD_HEAD: &str = "load: hip arc asked, healthy leg (deg)";

/// The programme table's heads for `rows`: the load is the thrust target,
/// or the hip arc asked when every week's kick is sized by it.
fn heads(rows: &[WeekRow]) -> [&'static str; 10] {
    let mut h = HEADS;
    if sized(rows) {
        h[1] = SIZED_LOAD_HEAD;
    }
    h
}

/// Every week's kick is sized by its hip arc.
fn sized(rows: &[WeekRow]) -> bool {
    !rows.is_empty() && rows.iter().all(|r| r.hip_arc_deg.is_some())
}

/// What the programme's load follows, and how many weeks were designed.
fn load_words(rows: &[WeekRow], designs: usize) -> String {
    let mut runs: Vec<(f64, f64, &str)> = Vec::new();
    for r in rows {
        match runs.last_mut() {
            Some(last) if last.2 == r.load => last.1 = r.week,
            _ => runs.push((r.week, r.week, r.load.as_str())),
        }
    }
    let steps: Vec<String> = runs
        .iter()
        .map(|(a, b, l)| {
            if a == b {
                format!("week {a}: {l}")
            } else {
                format!("weeks {a}-{b}: {l}")
            }
        })
        .collect();
    format!(
        "The load rises with the protocol's stages and never falls: {}. {} of the {} weeks needed their own design (weeks with the same limits and load share one).",
        steps.join("; "),
        designs,
        rows.len()
    )
}

/// programme.md.
pub fn markdown(name: &str, rows: &[WeekRow], designs: usize) -> String {
    let mut m = format!("# {name}: programme over {} weeks\n\n", rows.len());
    m.push_str("Each week is designed and verified on its own (its stage's limits and load, the surgeon's limits, the anatomical ones); arcs, torques and power are the operated leg's prescribed kick. Each week's full report is in its folder.\n\n");
    m.push_str(&format!("{}\n\n", load_words(rows, designs)));
    m.push_str(&format!(
        "| {} |\n|{}\n",
        heads(rows).join(" | "),
        "---|".repeat(HEADS.len())
    ));
    for r in rows {
        m.push_str(&format!("| {} |\n", cells(r).join(" | ")));
    }
    m.push('\n');
    for r in rows.iter().filter(|r| !r.safe) {
        m.push_str(&format!(
            "- week {}: {}\n",
            r.week,
            crate::report::plain_reason(&r.reasons.join("; "))
        ));
    }
    m.push_str(&format!(
        "\nAllowed ranges are clinical degrees ({}); the stage per week:\n\n",
        MOTIONS.join(", ")
    ));
    for (weeks, stage) in stage_runs(rows) {
        m.push_str(&format!("- {weeks}: {stage}\n"));
    }
    m
}

/// Consecutive weeks with the same stage, said once: ("Weeks 6-12", the
/// stage), ("Week 3", the stage).
fn stage_runs(rows: &[WeekRow]) -> Vec<(String, &str)> {
    let mut runs: Vec<(f64, f64, &str)> = Vec::new();
    for r in rows {
        match runs.last_mut() {
            Some(last) if last.2 == r.stage => last.1 = r.week,
            _ => runs.push((r.week, r.week, r.stage.as_str())),
        }
    }
    runs.into_iter()
        .map(|(a, b, s)| {
            let w = if a == b {
                format!("Week {a}")
            } else {
                format!("Weeks {a}-{b}")
            };
            (w, s)
        })
        .collect()
}

/// The load panel's words (title, axis, the two series) and values: the
/// thrust target and the thrust both legs give, or for a kick sized by its
/// hip arc the arc asked of the healthy leg and the operated leg's
/// prescribed hip arc.
fn load_series(rows: &[WeekRow]) -> ([&'static str; 4], Vec<f64>, Vec<f64>) {
    if sized(rows) {
        let asked = rows.iter().map(|r| r.hip_arc_deg.unwrap_or(f64::NAN));
        let done = rows.iter().map(|r| r.arcs_deg[0][1] - r.arcs_deg[0][0]);
        let words = [
            "load: the hip's arc each kick",
            "hip arc (deg)",
            "asked of the healthy leg (the prescribed load)",
            "operated leg, prescribed",
        ];
        return (words, asked.collect(), done.collect());
    }
    let words = [
        "load: thrust of both legs",
        "thrust (N)",
        "target (the prescribed load)",
        "given by the designed kick",
    ];
    let target = rows.iter().map(|r| r.target_thrust_n).collect();
    (words, target, rows.iter().map(|r| r.thrust_n).collect())
}

/// programme_load.svg: per week the load (the thrust target and the thrust
/// both legs give, or the hip arc asked and the operated leg's), and the
/// operated knee's allowed and prescribed peak flexion.
pub fn load_figure(path: &Path, name: &str, rows: &[WeekRow]) -> Result<(), ReportError> {
    let w: Vec<f64> = rows.iter().map(|r| r.week).collect();
    let (first, target, given) = load_series(rows);
    let allowed: Vec<f64> = rows
        .iter()
        .map(|r| r.allowed.get(1).map_or(f64::NAN, |k| k[1]))
        .collect();
    let knee: Vec<f64> = rows.iter().map(|r| r.arcs_deg[1][1]).collect();
    let panels = [
        Panel {
            title: first[0],
            y_label: first[1],
            series: vec![
                Series {
                    name: first[2],
                    x: &w,
                    y: &target,
                },
                Series {
                    name: first[3],
                    x: &w,
                    y: &given,
                },
            ],
            bands: vec![],
        },
        Panel {
            title: "operated knee",
            y_label: "knee flexion (deg)",
            series: vec![
                Series {
                    name: "allowed, at most",
                    x: &w,
                    y: &allowed,
                },
                Series {
                    name: "prescribed, at most",
                    x: &w,
                    y: &knee,
                },
            ],
            bands: vec![],
        },
    ];
    let title = format!("{name}: load and range week by week");
    plot::panel_plot(path, &title, "weeks after surgery", &panels).map_err(|error| {
        ReportError::Figure {
            path: path.to_path_buf(),
            error,
        }
    })
}

/// programme.html: self-contained and printable (A4 landscape), with the
/// load figure `figure` inlined.
pub fn html(
    name: &str,
    rows: &[WeekRow],
    designs: usize,
    figure: &Path,
) -> Result<String, ReportError> {
    let svg = super::html::inline_svg(figure)?;
    Ok(html_page(name, rows, designs, &svg))
}

/// The page of [`html`] around the figure's SVG.
fn html_page(name: &str, rows: &[WeekRow], designs: usize, svg: &str) -> String {
    let mut h = String::from("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">");
    h.push_str(&format!("<title>{}: programme</title><style>", esc(name)));
    h.push_str("body{font-family:'DejaVu Sans',Arial,sans-serif;font-size:10.5pt;margin:1.5em}table{border-collapse:collapse;width:100%}th,td{border:1px solid #ccc;padding:3px 6px;text-align:left}th{background:#f2f2f2}tr.unsafe td:last-child{color:#c62828;font-weight:bold}tr.safe td:last-child{color:#2c7a2c;font-weight:bold}.note{font-size:9pt;color:#444}@page{size:A4 landscape;margin:10mm}</style></head><body>\n");
    h.push_str(&format!(
        "<h1>{}: programme over {} weeks</h1>\n<p class=\"note\">Each week is designed and verified on its own; arcs, torques and power are the operated leg's prescribed kick. Follow a week's link for its full report.</p>\n<table id=\"programme\"><tr>",
        esc(name),
        rows.len()
    ));
    for head in heads(rows) {
        h.push_str(&format!("<th>{}</th>", esc(head)));
    }
    h.push_str("</tr>\n");
    for r in rows {
        let c = cells(r);
        h.push_str(&format!(
            "<tr class=\"{}\"><td><a href=\"{}/report.html\">{}</a></td>",
            if r.safe { "safe" } else { "unsafe" },
            esc(&r.folder),
            esc(&c[0])
        ));
        for v in &c[1..] {
            h.push_str(&format!("<td>{}</td>", esc(v)));
        }
        h.push_str("</tr>\n");
    }
    h.push_str(&format!(
        "</table>\n<p class=\"note\" id=\"load\">{}</p>\n<div id=\"load-figure\">{svg}</div>\n<ul class=\"note\">",
        esc(&load_words(rows, designs))
    ));
    for (weeks, stage) in stage_runs(rows) {
        h.push_str(&format!("<li>{}: {}.</li>", esc(&weeks), esc(stage)));
    }
    for r in rows.iter().filter(|r| !r.safe) {
        h.push_str(&format!(
            "<li>Week {}: not safe: {}.</li>",
            r.week,
            esc(&crate::report::plain_reason(&r.reasons.join("; ")))
        ));
    }
    h.push_str("</ul><p class=\"note\">Protocols vary by surgeon: always defer to the treating surgeon.</p></body></html>\n");
    h
}
