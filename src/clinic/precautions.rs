//! Hip precautions after arthroplasty as limits on the 3D leg's axes
//! (`data/hip_precautions_3d.csv`), by approach and week.

/// The table, compiled in.
pub const HIP_PRECAUTIONS_3D: &str = include_str!("../../data/hip_precautions_3d.csv");

/// One precaution: a one-sided limit on a coordinate during some weeks.
#[derive(Debug, Clone, PartialEq)]
pub struct Precaution {
    /// Protocol id (`tha_posterior`, `tha_anterior`).
    pub protocol: String,
    /// First week it applies.
    pub weeks_from: f64,
    /// Last week it applies.
    pub weeks_to: f64,
    /// The 3D leg's coordinate (`hip_flexion`, `hip_adduction`, `hip_rotation`).
    pub coordinate: String,
    /// `true`: the coordinate stays at or below the limit; `false`: at or above.
    pub upper: bool,
    /// The limit (deg).
    pub limit_deg: f64,
    /// The precaution in a clinician's words.
    pub text: String,
    /// Its source.
    pub source: String,
}

/// Every row of the table.
pub fn rows() -> Vec<Precaution> {
    HIP_PRECAUTIONS_3D
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| row(l).unwrap_or_else(|| panic!("data/hip_precautions_3d.csv: bad row {l}")))
        .collect()
}

fn row(line: &str) -> Option<Precaution> {
    let f: Vec<&str> = line.split(',').collect();
    (f.len() == 9).then_some(())?;
    Some(Precaution {
        protocol: f[0].to_string(),
        weeks_from: f[1].parse().ok()?,
        weeks_to: f[2].parse().ok()?,
        coordinate: f[3].to_string(),
        upper: match f[4] {
            "upper" => true,
            "lower" => false,
            _ => return None,
        },
        limit_deg: f[5].parse().ok()?,
        text: f[6].to_string(),
        source: f[7].to_string(),
    })
}

/// The protocols the table has.
pub fn protocols() -> Vec<String> {
    let mut ids: Vec<String> = rows().into_iter().map(|r| r.protocol).collect();
    ids.dedup();
    ids
}

/// The precautions of `protocol` in force at `week`.
pub fn active(protocol: &str, week: f64) -> Vec<Precaution> {
    rows()
        .into_iter()
        .filter(|r| r.protocol == protocol && r.weeks_from <= week && week <= r.weeks_to)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn posterior_precautions_apply_to_week_twelve() {
        let now = active("tha_posterior", 8.0);
        assert_eq!(now.len(), 3);
        assert!(now
            .iter()
            .any(|r| r.coordinate == "hip_rotation" && r.upper && r.limit_deg == 0.0));
        assert!(active("tha_posterior", 13.0).is_empty());
        assert_eq!(protocols(), vec!["tha_posterior", "tha_anterior"]);
    }
}
