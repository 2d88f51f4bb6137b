//! Target recordings for a fit: a CSV (comment lines start with `#`, then a
//! header) or an OpenSim `.mot`/`.sto` file (a header block closed by
//! `endheader`, then a whitespace-separated table). Only the time column
//! and the columns a fit maps are read; every problem is reported with the
//! file, the column (and line) and the fix.

use crate::io::InputError;
use std::path::Path;

/// The columns a fit reads from a recording, as numbers per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Values of the time column, one per sample (in the file's unit).
    pub time: Vec<f64>,
    /// One vector per requested column, in the order requested.
    pub columns: Vec<Vec<f64>>,
}

/// Read `time_column` and `columns` from the recording at `path`.
/// `min_samples` is the fewest samples the fit can use.
pub fn read_recording(
    path: &Path,
    time_column: &str,
    columns: &[&str],
    min_samples: usize,
) -> Result<Recording, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(
            path,
            "",
            format!("cannot read the data file ({e})"),
            "check the path (`fit.data` is relative to the problem file; --data to the working directory)",
        )
    })?;
    let opensim = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mot") || e.eq_ignore_ascii_case("sto"));
    parse_recording(path, &text, opensim, time_column, columns, min_samples)
}

/// Parse recording text (the path is for messages only). `opensim` selects
/// the `.mot`/`.sto` layout, otherwise CSV.
pub fn parse_recording(
    path: &Path,
    text: &str,
    opensim: bool,
    time_column: &str,
    columns: &[&str],
    min_samples: usize,
) -> Result<Recording, InputError> {
    let mut lines = text.lines().enumerate();
    if opensim {
        let mut closed = false;
        for (_, l) in lines.by_ref() {
            if l.trim().eq_ignore_ascii_case("endheader") {
                closed = true;
                break;
            }
        }
        if !closed {
            return Err(InputError::new(
                path,
                "",
                "has no `endheader` line",
                "an OpenSim .mot/.sto file needs its header block closed by `endheader`",
            ));
        }
    }
    let split = |l: &str| -> Vec<String> {
        if opensim {
            l.split_whitespace().map(str::to_string).collect()
        } else {
            l.split(',').map(|c| c.trim().to_string()).collect()
        }
    };
    let mut header: Option<Vec<String>> = None;
    let mut index: Vec<usize> = Vec::new();
    let mut time = Vec::new();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
    for (i, raw) in lines {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells = split(line);
        let Some(h) = &header else {
            let find = |name: &str| -> Result<usize, InputError> {
                cells.iter().position(|c| c == name).ok_or_else(|| {
                    InputError::new(
                        path,
                        name,
                        format!("is missing: no such column (the columns are: {})", cells.join(", ")),
                        "add the column to the data, or name an existing one in the problem's `fit` section",
                    )
                })
            };
            index.push(find(time_column)?);
            for c in columns {
                index.push(find(c)?);
            }
            header = Some(cells);
            continue;
        };
        if cells.len() != h.len() {
            let mut e = InputError::new(
                path,
                format!("line {}", i + 1),
                format!("has {} cells, the header has {}", cells.len(), h.len()),
                "give one value per column",
            );
            e.position = Some((i + 1, 1));
            return Err(e);
        }
        for (slot, &c) in index.iter().enumerate() {
            let v = crate::io::results::parse_cell(
                path,
                &h[c],
                i + 1,
                &cells[c],
                "replace missing or non-finite samples (gap-fill them) or drop the row",
            )?;
            if slot == 0 {
                if let Some(&prev) = time.last() {
                    if v <= prev {
                        return Err(InputError::new(
                            path,
                            format!("{} (line {})", h[c], i + 1),
                            format!("{v} does not increase after {prev}"),
                            "sort the rows by time, without repeated times",
                        ));
                    }
                }
                time.push(v);
            } else {
                cols[slot - 1].push(v);
            }
        }
    }
    if header.is_none() {
        return Err(InputError::new(
            path,
            "",
            "has no header line",
            "add a header line naming the columns, then the data rows",
        ));
    }
    if time.len() < min_samples {
        return Err(InputError::new(
            path,
            time_column,
            format!(
                "has {} samples; this fit needs at least {min_samples}",
                time.len()
            ),
            "give a longer recording, or fit fewer parameters",
        ));
    }
    Ok(Recording {
        time,
        columns: cols,
    })
}
