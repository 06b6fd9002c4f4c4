//! [`Truth`]: a reference trajectory interpolated at any time.

use super::*;

/// A reference trajectory (`t, x, y, theta`: s, m, m, rad), interpolated at any time within it.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    pub(super) rows: Vec<(f64, [f64; 3])>,
}

impl Truth {
    /// Reads a CSV with the columns `t, x, y, theta` (any order, a header row; other columns
    /// ignored); times must increase.
    pub fn from_csv(path: &Path) -> Result<Self, ExperimentError> {
        let bad = |got: String| ExperimentError::Invalid {
            field: "truth",
            expected: "a CSV with columns t, x, y, theta (s, m, m, rad) and increasing times",
            got,
        };
        let mut reader =
            csv::Reader::from_path(path).map_err(|e| bad(format!("{}: {e}", path.display())))?;
        let headers = reader
            .headers()
            .map_err(|e| bad(format!("{}: {e}", path.display())))?
            .clone();
        let col = |name: &str| {
            headers
                .iter()
                .position(|h| h.trim() == name)
                .ok_or_else(|| bad(format!("{}: no column {name:?}", path.display())))
        };
        let cols = [col("t")?, col("x")?, col("y")?, col("theta")?];
        let mut rows: Vec<(f64, [f64; 3])> = Vec::new();
        for (i, record) in reader.records().enumerate() {
            let record = record.map_err(|e| bad(format!("{}: {e}", path.display())))?;
            let mut v = [0.0; 4];
            for (k, &c) in cols.iter().enumerate() {
                v[k] = record
                    .get(c)
                    .and_then(|s| s.trim().parse::<f64>().ok())
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        bad(format!(
                            "{}: row {}: not a finite number",
                            path.display(),
                            i + 2
                        ))
                    })?;
            }
            if rows.last().is_some_and(|(t, _)| v[0] <= *t) {
                return Err(bad(format!(
                    "{}: row {}: time does not increase",
                    path.display(),
                    i + 2
                )));
            }
            rows.push((v[0], [v[1], v[2], v[3]]));
        }
        if rows.is_empty() {
            return Err(bad(format!("{}: no rows", path.display())));
        }
        Ok(Self { rows })
    }

    /// A truth of `(t, [x, y, θ])` rows with increasing times.
    pub fn from_rows(rows: Vec<(f64, [f64; 3])>) -> Self {
        Self { rows }
    }

    /// The pose at `t`, interpolated; `None` outside the truth's time span.
    pub fn at(&self, t: f64) -> Option<[f64; 3]> {
        interpolate(&self.rows, t, f64::INFINITY)
    }
}

/// Linear interpolation of `(t, [x, y, θ])` rows at `t` (θ along the shorter way round), when
/// `t` lies within them and the two rows around it are at most `max_gap` apart.
pub(super) fn interpolate(rows: &[(f64, [f64; 3])], t: f64, max_gap: f64) -> Option<[f64; 3]> {
    let k = rows.partition_point(|(s, _)| *s <= t);
    if k == 0 {
        return None;
    }
    let (t0, p0) = rows[k - 1];
    if t0 == t {
        return Some(p0);
    }
    let (t1, p1) = *rows.get(k)?;
    if t1 - t0 > max_gap {
        return None;
    }
    let u = (t - t0) / (t1 - t0);
    Some([
        p0[0] + u * (p1[0] - p0[0]),
        p0[1] + u * (p1[1] - p0[1]),
        wrap_angle(p0[2] + u * wrap_angle(p1[2] - p0[2])),
    ])
}
