//! `monitor compare`: two runs' trajectories side by side, sample for sample. With a
//! controller binary swapped between two lockstep runs of one scenario (or a rig run against
//! `ctrl-proc simulate`), the largest difference per signal says whether the new build
//! behaves as the old one, and `--tol` turns that into a pass or a fail.

use rig_vocab::RigError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Columns that are wall-clock measurements of one run, not its trajectory.
const NOT_TRAJECTORY: [&str; 7] =
    ["seq", "t", "u_seq", "t_pub_ns", "wake_latency_ns", "round_trip_ns", "flags"];

/// One signal's difference between the runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Diff {
    pub column: String,
    /// max |a - b| over the common samples (inf where only one side is NaN).
    pub max_abs: f64,
    /// The simulated time of that largest difference (s).
    pub at_t: f64,
    pub rms: f64,
    /// The bound given with --tol, if any.
    pub tol: Option<f64>,
}

impl Diff {
    pub fn pass(&self) -> bool {
        self.tol.is_none_or(|tol| self.max_abs <= tol)
    }
}

#[derive(Debug, Clone)]
pub struct Comparison {
    pub common_samples: usize,
    pub only_a: usize,
    pub only_b: usize,
    /// A run was compared with a simulate CSV: the run's `u` was taken one period later.
    pub u_shifted: bool,
    /// The files whose last row was cut short and left out.
    pub cut: Vec<PathBuf>,
    pub diffs: Vec<Diff>,
}

struct Table {
    path: PathBuf,
    head: Vec<String>,
    rows: Vec<Vec<f64>>,
    /// Its last row was cut short (a run killed while writing) and is left out.
    cut: bool,
}

/// A run folder's samples.csv, or a CSV file (`ctrl-proc simulate`, `plant-proc simulate`).
fn read(path: &Path) -> Result<Table, RigError> {
    let path = if path.is_dir() { path.join("samples.csv") } else { path.to_path_buf() };
    let bad = |e: &dyn std::fmt::Display| RigError::usage(format!("{}: {e}", path.display()));
    let mut r = csv::ReaderBuilder::new().flexible(true).from_path(&path).map_err(|e| bad(&e))?;
    let head: Vec<String> = r.headers().map_err(|e| bad(&e))?.iter().map(String::from).collect();
    if !head.iter().any(|h| h == "t") {
        return Err(bad(&"no column 't' (a samples.csv or a simulate CSV is expected)"));
    }
    let records: Vec<csv::StringRecord> =
        r.records().collect::<Result<_, _>>().map_err(|e| bad(&e))?;
    let mut rows = Vec::new();
    let mut cut = false;
    for (i, rec) in records.iter().enumerate() {
        let row: Result<Vec<f64>, _> = rec.iter().map(|v| v.trim().parse::<f64>()).collect();
        match row {
            Ok(row) if row.len() == head.len() => rows.push(row),
            // The last row of a run killed while writing: left out, and said so.
            _ if i + 1 == records.len() => cut = true,
            Ok(row) => {
                let why =
                    format!("row {}: {} fields, the header has {}", i + 2, row.len(), head.len());
                return Err(bad(&why));
            }
            Err(e) => return Err(bad(&format!("row {}: {e}", i + 2))),
        }
    }
    let it = head.iter().position(|h| h == "t").unwrap_or(0);
    let mut seen: HashMap<i64, usize> = HashMap::new();
    for (i, row) in rows.iter().enumerate() {
        if let Some(first) = seen.insert(key(row[it]), i) {
            return Err(bad(&format!(
                "rows {} and {} have the same simulated time t = {} s: not one run's samples",
                first + 2,
                i + 2,
                row[it]
            )));
        }
    }
    Ok(Table { path, head, rows, cut })
}

/// Nanoseconds of simulated time: the join key (both sides step the same dt from 0).
fn key(t: f64) -> i64 {
    (t * 1e9).round() as i64
}

/// A run's input columns (`I_m` for the EPS) are the inputs applied over the period that
/// ended at t (docs/protocol.md, `u_applied`); a simulate CSV's are the command issued at t.
/// To meet the CSV, the run's row at t takes the inputs of its row at t + dt; its last row,
/// with no successor, is left out. The inputs are the columns `inputs` names.
fn shift_u(run: &mut Table, dt: f64, inputs: &[String]) {
    let Some(it) = col(run, "t") else { return };
    let iu: Vec<usize> = inputs.iter().filter_map(|n| col(run, n)).collect();
    if iu.is_empty() {
        return;
    }
    let next: HashMap<i64, Vec<f64>> =
        run.rows.iter().map(|r| (key(r[it] - dt), iu.iter().map(|&i| r[i]).collect())).collect();
    run.rows.retain_mut(|r| match next.get(&key(r[it])) {
        Some(u) => {
            for (&i, &v) in iu.iter().zip(u) {
                r[i] = v;
            }
            true
        }
        None => false,
    });
}

/// The inputs of the run whose samples are `samples`: the columns its commands.csv has beside
/// the command's own stamps (`I_m`, the EPS's, when there is no commands.csv).
fn run_inputs(samples: &Path) -> Vec<String> {
    let fixed = ["answers_seq", "t_recv_ns", "t_pub_ns", "exec_ns", "controller"];
    let commands = samples.with_file_name("commands.csv");
    let head =
        std::fs::read_to_string(commands).ok().and_then(|t| t.lines().next().map(String::from));
    match head {
        Some(h) => h.split(',').filter(|c| !fixed.contains(c)).map(String::from).collect(),
        None => vec!["I_m".into()],
    }
}

fn col(t: &Table, n: &str) -> Option<usize> {
    t.head.iter().position(|h| h == n)
}

/// Compares `a` with `b` on their common simulated times; `tols` are (column, bound) pairs.
pub fn compare(a: &Path, b: &Path, tols: &[(String, f64)]) -> Result<Comparison, RigError> {
    let (mut ta, mut tb) = (read(a)?, read(b)?);
    // A run folder's samples.csv has `seq`; a simulate CSV has not.
    let u_shifted = col(&ta, "seq").is_some() != col(&tb, "seq").is_some();
    if u_shifted {
        let (run, sim) = if col(&ta, "seq").is_some() { (&mut ta, &tb) } else { (&mut tb, &ta) };
        let it = col(sim, "t").unwrap_or(0);
        if let [r0, r1, ..] = sim.rows.as_slice() {
            let inputs = run_inputs(&run.path);
            shift_u(run, r1[it] - r0[it], &inputs);
        }
    }
    let columns: Vec<&String> = ta
        .head
        .iter()
        .filter(|h| !NOT_TRAJECTORY.contains(&h.as_str()) && col(&tb, h).is_some())
        .collect();
    for (c, _) in tols {
        if !columns.contains(&c) {
            let known: Vec<&str> = columns.iter().map(|s| s.as_str()).collect();
            return Err(RigError::usage(format!(
                "--tol {c}: not a signal of both {} and {} (common: {})",
                ta.path.display(),
                tb.path.display(),
                known.join(", ")
            )));
        }
    }
    let (it_a, it_b) = (col(&ta, "t").unwrap_or(0), col(&tb, "t").unwrap_or(0));
    let by_t: HashMap<i64, &Vec<f64>> = tb.rows.iter().map(|r| (key(r[it_b]), r)).collect();
    let pairs: Vec<(&Vec<f64>, &Vec<f64>)> =
        ta.rows.iter().filter_map(|r| by_t.get(&key(r[it_a])).map(|s| (r, *s))).collect();
    if pairs.is_empty() {
        return Err(RigError::usage(format!(
            "{} and {}: no sample at a common simulated time",
            ta.path.display(),
            tb.path.display()
        )));
    }
    let diffs = columns
        .iter()
        .map(|c| {
            let (ia, ib) = (col(&ta, c).unwrap_or(0), col(&tb, c).unwrap_or(0));
            let (mut max_abs, mut at_t, mut sq) = (0.0_f64, pairs[0].0[it_a], 0.0);
            for (ra, rb) in &pairs {
                let (x, y) = (ra[ia], rb[ib]);
                // A dropout (NaN) on both sides is the same; on one side it is a difference.
                let d = if x.is_nan() && y.is_nan() {
                    0.0
                } else if x.is_nan() || y.is_nan() {
                    f64::INFINITY
                } else {
                    (x - y).abs()
                };
                if d > max_abs {
                    (max_abs, at_t) = (d, ra[it_a]);
                }
                sq += d * d;
            }
            Diff {
                column: c.to_string(),
                max_abs,
                at_t,
                rms: (sq / pairs.len() as f64).sqrt(),
                tol: tols.iter().find(|(n, _)| n == *c).map(|(_, v)| *v),
            }
        })
        .collect();
    Ok(Comparison {
        common_samples: pairs.len(),
        only_a: ta.rows.len() - pairs.len(),
        only_b: tb.rows.len() - pairs.len(),
        u_shifted,
        cut: [&ta, &tb].iter().filter(|t| t.cut).map(|t| t.path.clone()).collect(),
        diffs,
    })
}

/// "COLUMN=BOUND" of --tol.
pub fn parse_tol(s: &str) -> Result<(String, f64), RigError> {
    s.split_once('=')
        .and_then(|(c, v)| Some((c.trim().to_string(), v.trim().parse::<f64>().ok()?)))
        .filter(|(c, v)| !c.is_empty() && *v >= 0.0)
        .ok_or_else(|| {
            RigError::usage(format!("--tol '{s}': expected COLUMN=BOUND, BOUND a number >= 0"))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CSV whose simulated times repeat is refused naming the rows; a killed run's last row,
    /// cut short, is left out and said so.
    #[test]
    fn repeated_times_are_refused_and_a_cut_last_row_is_left_out() {
        let d = std::env::temp_dir().join(format!("compare_cut{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let good = d.join("good.csv");
        std::fs::write(&good, "t,u\n0,1\n0.001,2\n0.002,3\n").unwrap();
        let twice = d.join("twice.csv");
        std::fs::write(&twice, "t,u\n0,1\n0.001,2\n0.001,3\n").unwrap();
        let e = compare(&twice, &good, &[]).unwrap_err();
        assert!(e.msg.contains("rows 3 and 4 have the same simulated time"), "{e}");
        let cut = d.join("cut.csv");
        std::fs::write(&cut, "t,u\n0,1\n0.001,2\n0.0").unwrap();
        let c = compare(&cut, &good, &[]).unwrap();
        assert_eq!((c.common_samples, c.only_b, c.cut.clone()), (2, 1, vec![cut.clone()]));
        std::fs::write(&cut, "t,u\n0,1\n0.0\n0.002,3\n").unwrap();
        assert!(compare(&cut, &good, &[]).unwrap_err().msg.contains("row 3"));
        std::fs::remove_dir_all(&d).unwrap();
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn compare_joins_on_simulated_time_and_bounds_each_signal() {
        let d = std::env::temp_dir().join(format!("eps-hil-compare-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        // Two runs; b lacks t = 0.003 and has an extra row; I_m differs by 0.5 at t = 0.002; T_sen is a
        // dropout on both sides at t = 0.001.
        let a = write(&d, "a.csv", "seq,t,I_m,T_sen,round_trip_ns\n0,0,1,2,5\n1,0.001,1,NaN,9\n2,0.002,1,2,7\n3,0.003,1,2,1\n");
        let b = write(
            &d,
            "b.csv",
            "seq,t,T_sen,I_m\n0,0,2,1\n1,0.001,NaN,1\n2,0.002,2,1.5\n4,0.004,2,1\n",
        );
        let c = compare(&a, &b, &[("I_m".into(), 0.1)]).unwrap();
        assert_eq!((c.common_samples, c.only_a, c.only_b), (3, 1, 1));
        let cols: Vec<&str> = c.diffs.iter().map(|x| x.column.as_str()).collect();
        assert_eq!(cols, ["I_m", "T_sen"], "wall-clock columns are not compared");
        let u = &c.diffs[0];
        assert_eq!((u.max_abs, u.at_t, u.pass()), (0.5, 0.002, false));
        assert!((u.rms - (0.25_f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!((c.diffs[1].max_abs, c.diffs[1].pass()), (0.0, true));
        let e = compare(&a, &b, &[("x_r".into(), 0.1)]).unwrap_err();
        assert!(e.msg.contains("--tol x_r") && e.msg.contains("common: I_m, T_sen"), "{}", e.msg);
        let half = write(&d, "half.csv", "t,I_m\n0,NaN\n");
        let c = compare(&half, &a, &[]).unwrap();
        assert_eq!(c.diffs[0].max_abs, f64::INFINITY, "NaN on one side only");
        // A run (with seq) against a simulate CSV: the run's I_m one period later meets the CSV's.
        let run = write(&d, "run.csv", "seq,t,I_m\n0,0,0\n1,0.001,5\n2,0.002,6\n");
        let sim = write(&d, "sim.csv", "t,I_m\n0,5\n0.001,6\n0.002,7\n");
        let c = compare(&run, &sim, &[("I_m".into(), 0.0)]).unwrap();
        assert!(c.u_shifted && c.diffs[0].pass(), "{c:?}");
        assert_eq!((c.common_samples, c.only_b), (2, 1));
        assert!(
            parse_tol("u=1e-9").is_ok() && parse_tol("u").is_err() && parse_tol("u=-1").is_err()
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
