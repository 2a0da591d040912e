//! A time series read from a two-column CSV file (time in s, value), evaluated without
//! allocation by binary search.

use rig_vocab::RigError;
use std::path::Path;

/// How a table is evaluated between its rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interp {
    /// Linear between rows (a continuous signal such as T_d).
    Linear,
    /// The value of the last row at or before t (a sampled command).
    Hold,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    t: Vec<f64>,
    v: Vec<f64>,
    interp: Interp,
}

impl Table {
    /// Reads `path`: an optional header line, then rows `t,value` with t strictly increasing.
    pub fn from_csv(path: &Path, interp: Interp) -> Result<Self, RigError> {
        let name = path.display().to_string();
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_path(path)
            .map_err(|e| RigError::usage(format!("{name}: cannot read: {e}")))?;
        let (mut t, mut v) = (Vec::new(), Vec::new());
        for (i, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(|e| RigError::usage(format!("{name}: {e}")))?;
            let line = rec.position().map(|p| p.line()).unwrap_or(i as u64 + 1);
            if rec.len() != 2 {
                return Err(RigError::usage(format!(
                    "{name}:{line}: expected 2 columns (t,value), got {}",
                    rec.len()
                )));
            }
            let parse = |s: &str| s.parse::<f64>().ok().filter(|x| x.is_finite());
            match (parse(&rec[0]), parse(&rec[1])) {
                (Some(ti), Some(vi)) => {
                    if let Some(&last) = t.last() {
                        if ti <= last {
                            return Err(RigError::usage(format!(
                                "{name}:{line}: time {ti} is not after the previous row's {last}"
                            )));
                        }
                    }
                    t.push(ti);
                    v.push(vi);
                }
                _ if i == 0 => continue, // header
                _ => {
                    return Err(RigError::usage(format!(
                        "{name}:{line}: '{},{}' is not a pair of finite numbers",
                        &rec[0], &rec[1]
                    )))
                }
            }
        }
        if t.is_empty() {
            return Err(RigError::usage(format!("{name}: no data rows")));
        }
        Ok(Self { t, v, interp })
    }

    /// Value at time t; constant beyond both ends.
    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        let n = self.t.len();
        let i = self.t.partition_point(|&ti| ti <= t);
        if i == 0 {
            return self.v[0];
        }
        if i == n || self.interp == Interp::Hold {
            return self.v[i - 1];
        }
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let w = (t - t0) / (t1 - t0);
        self.v[i - 1] * (1.0 - w) + self.v[i] * w
    }
}
