//! handout.html: one printable page for the patient, in plain words and
//! large type: the kick rate as metronome beats, the sets, rest and
//! sessions, what the kick feels like, when to stop and how to be held in
//! the water. Read off the operated leg's prescription and the session's
//! dose; a kick that is NOT SAFE gives no instructions.

use super::dose::metronome_bpm;
use super::html::esc;
use super::prescription::{LegPrescription, Prescription};
use super::ReportInput;
use crate::clinic::dose::{Dose, DoseItem};

/// The handout's style sheet: large type on screen and on one A4 page.
const CSS: &str = "
body { font-family: 'DejaVu Sans', Arial, sans-serif; color: #000; max-width: 180mm; margin: 1em auto; padding: 0 1em; font-size: 17pt; line-height: 1.4; }
h1 { font-size: 24pt; margin: 0 0 .2em; } h2 { font-size: 19pt; margin: .7em 0 .2em; }
p, li { margin: .15em 0; } ul { margin: .1em 0 .3em 1.1em; padding: 0; }
.big { font-size: 21pt; font-weight: bold; } .stop { border: 3px solid #b00; padding: .3em .6em; border-radius: 6px; }
.small { font-size: 12pt; color: #333; } .notyet { border: 4px solid #b00; padding: .6em; font-size: 20pt; font-weight: bold; }
@page { size: A4; margin: 12mm; }
@media print { body { margin: 0; max-width: none; font-size: 14pt; line-height: 1.3; } h1 { font-size: 20pt; } h2 { font-size: 16pt; margin: .5em 0 .1em; } .big { font-size: 17pt; } }
";

/// A whole number as words a person writes: "4", "30".
fn whole(it: &DoseItem) -> String {
    it.number()
        .map_or_else(|| it.value.clone(), |v| format!("{v:.0}"))
}

/// "(set by your physiotherapist)" after a number no source backs.
fn own(it: &DoseItem) -> &'static str {
    if it.unsourced() {
        " (a starting point: your physiotherapist may change it)"
    } else {
        ""
    }
}

/// The rule in the patient's words (the value when the table has none).
fn words(it: &DoseItem) -> String {
    if it.patient.is_empty() {
        it.value.clone()
    } else {
        it.patient.clone()
    }
}

/// The kick: metronome, sets, rest, sessions.
fn kick_block(d: &Dose, kicks_per_minute: f64) -> String {
    format!(
        "<h2>Your kick</h2>\n<p id=\"rate\" class=\"big\">Metronome: {bpm:.0} beats per minute</p>\n<p>Kick one foot down on each beat, right and left in turn (each leg kicks {kpm:.0} times a minute).</p>\n<p id=\"sets\" class=\"big\">{sets} sets of {secs} seconds</p>\n<p id=\"rest\">Rest {rest} seconds between sets.{own}</p>\n<p id=\"sessions\"><b>{n} sessions a week</b>, each pool session about {mins} minutes in all{n_own}.</p>\n",
        bpm = metronome_bpm(kicks_per_minute),
        kpm = kicks_per_minute,
        sets = whole(&d.sets),
        secs = whole(&d.set_seconds),
        own = if d.sets.unsourced() || d.set_seconds.unsourced() || d.rest_seconds.unsourced() {
            " The sets and the rest are a starting point: your physiotherapist may change them."
        } else {
            ""
        },
        rest = whole(&d.rest_seconds),
        n = whole(&d.sessions_per_week),
        mins = whole(&d.session_minutes),
        n_own = own(&d.sessions_per_week),
    )
}

/// Before the kick: warm-up, support, depth, the water's warmth.
fn before_block(d: &Dose, prone: bool) -> String {
    let lie = if prone {
        "Lie face down."
    } else {
        "Lie on your back."
    };
    format!(
        "<h2>Before you start</h2>\n<ul>\n<li>Warm up for {} minutes with gentle movement in the water.</li>\n<li id=\"support\">{} {lie}</li>\n<li>{}</li>\n<li>Warm water, about {} degrees Celsius, is best.</li>\n</ul>\n",
        whole(&d.warm_up_minutes),
        esc(&words(&d.support)),
        esc(&words(&d.water_depth)),
        whole(&d.water_temperature_c)
    )
}

/// A hip angle in a patient's words: degrees in front of the body
/// (flexion), behind it (extension) or in line with it.
fn thigh_words(deg: f64) -> String {
    match person(deg.abs()).as_str() {
        "0" => "in line with your body".to_string(),
        a if deg < 0.0 => format!("{a} degrees behind your body"),
        a => format!("{a} degrees in front of your body"),
    }
}

/// What the kick feels like, from the operated leg's arcs.
fn feel_block(leg: &LegPrescription) -> String {
    let mut h = String::from("<h2>What you should feel</h2>\n<ul id=\"feel\">\n");
    let [h0, h1] = leg.hip_flexion_deg;
    h.push_str(&format!(
        "<li>Your thigh swings from {} to {}.</li>\n",
        thigh_words(h0),
        thigh_words(h1)
    ));
    if let Some([k0, k1]) = leg.arc(1) {
        let straight = if k0 < 1.0 {
            "straightens fully".to_string()
        } else {
            format!(
                "never straightens fully (it stays bent by about {} degrees)",
                person(k0)
            )
        };
        h.push_str(&format!(
            "<li>Your knee {straight} and bends to about {} degrees at most (straight is 0, a right angle is 90).</li>\n",
            person(k1)
        ));
    }
    if !leg.active.get(2).copied().unwrap_or(true) {
        h.push_str("<li>Keep your ankle loose: let the water move your foot.</li>\n");
    }
    h.push_str(&format!(
        "<li>Your feet move about {} centimetres up and down.</li>\n</ul>\n",
        person(leg.toe_excursion_cm)
    ));
    h
}

/// A number as a person writes it: whole, no "-0".
fn person(x: f64) -> String {
    let r = x.round();
    if r == 0.0 {
        "0".into()
    } else {
        format!("{r:.0}")
    }
}

/// When to stop: pain and swelling.
fn stop_block(d: &Dose) -> String {
    format!(
        "<div id=\"stop\" class=\"stop\"><h2>When to stop</h2>\n<p><b>Pain:</b> {}</p>\n<p><b>Swelling:</b> {}</p></div>\n",
        esc(&words(&d.stop_pain)),
        esc(&words(&d.stop_swelling))
    )
}

/// The page's heading: what the patient had and when.
fn heading(input: &ReportInput) -> String {
    let side = input.legs.first().map_or(String::new(), |l| {
        format!(" on your {} leg", l.name.side.name())
    });
    format!(
        "<h1>Your pool kick</h1>\n<p>{}</p>\n",
        esc(&input.condition_words.replacen("{side}", &side, 1))
    )
}

/// The whole handout page.
pub fn page(input: &ReportInput, p: &Prescription) -> String {
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>Your pool kick</title><style>{CSS}</style></head><body>\n"
    );
    h.push_str(&heading(input));
    let leg = super::prescription::operated_and_healthy(&p.legs).0;
    if input.verdict.safe {
        h.push_str(&kick_block(&input.dose, p.kicks_per_minute));
        h.push_str(&before_block(&input.dose, input.up > 0.0));
        h.push_str(&feel_block(leg));
    } else {
        h.push_str("<p id=\"not-yet\" class=\"notyet\">Do not start this kick yet. Your physiotherapist is still checking it and will give you a new sheet.</p>\n");
    }
    h.push_str(&stop_block(&input.dose));
    h.push_str("<p class=\"small\">Your surgeon's and physiotherapist's advice comes first. Bring this sheet to your next session.</p>\n</body></html>\n");
    h
}
