//! Pass criteria of a run: `checks = ["round_trip_ns.p99_9 <= 50000", "verdict.class ==
//! stable", ...]` in a scenario (or `monitor run --check`), each a figure of summary.json, a
//! comparison and a value. The monitor judges them after the run, records them in summary.json
//! and junit.xml, and exits 1 when one fails, so that a CI job can gate a controller build on
//! a rig run.

use serde::Serialize;
use serde_json::Value;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl Op {
    /// Two-character operators first, so that "<=" is not read as "<".
    const ALL: [(&'static str, Op); 6] = [
        ("==", Op::Eq),
        ("!=", Op::Ne),
        ("<=", Op::Le),
        (">=", Op::Ge),
        ("<", Op::Lt),
        (">", Op::Gt),
    ];

    fn ordering(self) -> bool {
        !matches!(self, Op::Eq | Op::Ne)
    }

    fn holds(self, got: &Value, want: &Value) -> bool {
        match (got.as_f64(), want.as_f64()) {
            (Some(g), Some(w)) => match self {
                Op::Eq => g == w,
                Op::Ne => g != w,
                Op::Lt => g < w,
                Op::Le => g <= w,
                Op::Gt => g > w,
                Op::Ge => g >= w,
            },
            // A missing figure (null: never settled, no first mismatch) meets no bound.
            _ => match self {
                Op::Eq => got == want,
                Op::Ne => !got.is_null() && got != want,
                _ => false,
            },
        }
    }
}

/// One criterion: a path into summary.json (`*` for every element of a list), a comparison
/// and the value to compare with.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    text: String,
    path: Vec<String>,
    op: Op,
    want: Value,
}

/// What a check found after the run.
#[derive(Debug, Clone, Serialize)]
pub struct CheckResult {
    pub check: String,
    pub pass: bool,
    /// The figure (with `*`: the first element that failed, else the last one).
    pub value: Value,
    /// With `*`: how many elements were judged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elements: Option<usize>,
}

impl Check {
    /// Parses "PATH OP VALUE" and checks PATH and VALUE against `shape`, a summary.json of the
    /// same form as the run's (every list with one element, every optional part present).
    pub fn parse(text: &str, shape: &Value) -> Result<Self, String> {
        let (at, sym, op) = Op::ALL
            .iter()
            .filter_map(|&(sym, op)| text.find(sym).map(|at| (at, sym, op)))
            .min_by_key(|&(at, sym, _)| (at, std::cmp::Reverse(sym.len())))
            .ok_or_else(|| {
                format!("'{text}': expected PATH OP VALUE, OP one of == != < <= > >=")
            })?;
        let (lhs, rhs) = (text[..at].trim(), text[at + sym.len()..].trim());
        if lhs.is_empty() || rhs.is_empty() {
            return Err(format!("'{text}': expected PATH OP VALUE"));
        }
        let path: Vec<String> = lhs.split('.').map(str::to_string).collect();
        let want = match rhs {
            "true" => Value::Bool(true),
            "false" => Value::Bool(false),
            "null" => Value::Null,
            _ => match rhs.parse::<f64>() {
                Ok(x) if x.is_finite() => serde_json::json!(x),
                _ => Value::String(rhs.trim_matches('"').to_string()),
            },
        };
        let mut node = shape;
        for (i, key) in path.iter().enumerate() {
            let next = match (node, key.as_str()) {
                (Value::Array(a), "*") => a.first(),
                (Value::Object(m), k) => m.get(k),
                _ => None,
            };
            node = next.ok_or_else(|| {
                let known: Vec<&str> = match node {
                    Value::Object(m) => m.keys().map(String::as_str).collect(),
                    Value::Array(_) => vec!["*"],
                    _ => vec![],
                };
                let prefix = path[..i].join(".");
                let place = if prefix.is_empty() { "summary.json".into() } else { prefix };
                let hint = rig_vocab::suggest::nearest(key, known.iter().copied())
                    .map_or(String::new(), |k| format!("did you mean '{k}'? "));
                format!("'{text}': {place} has no '{key}' ({hint}known: {})", known.join(", "))
            })?;
        }
        match node {
            Value::Object(_) | Value::Array(_) => {
                return Err(format!("'{text}': {lhs} is not a single figure"));
            }
            Value::Number(_) if !want.is_number() => {
                return Err(format!("'{text}': {lhs} is a number, '{rhs}' is not"));
            }
            Value::String(_) | Value::Bool(_) if op.ordering() => {
                return Err(format!("'{text}': {lhs} takes only == or !="));
            }
            Value::Bool(_) if !want.is_boolean() => {
                return Err(format!("'{text}': {lhs} is true or false, '{rhs}' is not"));
            }
            Value::String(_) if !want.is_string() => {
                return Err(format!("'{text}': {lhs} is a word, '{rhs}' is not"));
            }
            _ => {}
        }
        Ok(Self { text: text.trim().to_string(), path, op, want })
    }

    /// Judges the check on a run's summary.json.
    pub fn judge(&self, summary: &Value) -> CheckResult {
        let mut found: Vec<&Value> = vec![summary];
        let mut listed = false;
        for key in &self.path {
            found = found
                .into_iter()
                .flat_map(|v| match (v, key.as_str()) {
                    (Value::Array(a), "*") => a.iter().collect::<Vec<_>>(),
                    (v, k) => v.get(k).into_iter().collect(),
                })
                .collect();
            listed |= key == "*";
        }
        let failed = found.iter().find(|v| !self.op.holds(v, &self.want));
        CheckResult {
            check: self.text.clone(),
            // An empty list meets no check: a criterion on the swaps of a run without any.
            pass: failed.is_none() && !found.is_empty(),
            value: failed.or(found.last()).map_or(Value::Null, |v| (*v).clone()),
            elements: listed.then_some(found.len()),
        }
    }
}

/// A finished run judged again: why the run itself failed (from its summary.json) and each
/// check's verdict. The run fails when either is not empty or not passed.
#[derive(Debug, Clone)]
pub struct FolderVerdict {
    /// The run's own `failures`; a summary.json without them says nothing of how its run
    /// ended, which is a failure too.
    pub failures: Vec<String>,
    pub results: Vec<CheckResult>,
}

/// The `failures` a summary.json records, or one failure when it records none (a summary
/// from before they were recorded, or one written by hand, says nothing of its run's end).
pub fn run_failures(summary: &Value) -> Vec<String> {
    match summary.get("failures") {
        Some(Value::Array(a)) => {
            a.iter().map(|v| v.as_str().map_or_else(|| v.to_string(), str::to_string)).collect()
        }
        _ => vec!["summary.json does not say how the run ended (no 'failures')".into()],
    }
}

/// Judges `checks` on a finished run (its folder or its summary.json); with `junit`, writes
/// the verdicts there too. A check that names no figure is a usage error, as before a run.
pub fn judge_folder(
    run: &std::path::Path,
    checks: &[String],
    junit_path: Option<&std::path::Path>,
) -> Result<FolderVerdict, rig_vocab::RigError> {
    use rig_vocab::RigError;
    let p = if run.is_dir() { run.join("summary.json") } else { run.to_path_buf() };
    let text = std::fs::read_to_string(&p)
        .map_err(|e| RigError::usage(format!("{}: cannot read: {e}", p.display())))?;
    let summary: Value = serde_json::from_str(&text)
        .map_err(|e| RigError::usage(format!("{}: not a summary.json: {e}", p.display())))?;
    let shape = crate::run::Summary::shape();
    let mut results = Vec::new();
    for t in checks {
        let c = Check::parse(t, &shape).map_err(|e| RigError::usage(format!("--check {e}")))?;
        results.push(c.judge(&summary));
    }
    let failures = run_failures(&summary);
    if let Some(j) = junit_path {
        let name = summary["scenario"].as_str().unwrap_or("run");
        let wall_s = summary["wall_s"].as_f64().unwrap_or(0.0);
        crate::run::write_atomic(j, junit(name, &failures, &results, wall_s).as_bytes())
            .map_err(|e| RigError::run(format!("{}: {e}", j.display())))?;
    }
    Ok(FolderVerdict { failures, results })
}

/// The run as a JUnit report, which CI servers show as tests: a "run" case first, failing
/// with `failures` (why the run itself failed; a run that failed makes no check pass), then
/// a case per check with the value it found. The suite carries the run's wall time.
pub fn junit(suite: &str, failures: &[String], results: &[CheckResult], wall_s: f64) -> String {
    use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
    let failed = |message: String| {
        let mut st = TestCaseStatus::non_success(NonSuccessKind::Failure);
        st.set_message(message);
        st
    };
    let time = std::time::Duration::from_secs_f64(wall_s.max(0.0));
    let mut s = TestSuite::new(suite);
    s.set_time(time);
    let status = match failures {
        [] => TestCaseStatus::success(),
        f => failed(f.join("; ")),
    };
    let mut run = TestCase::new("run", status);
    run.set_classname(suite).set_time(time);
    s.add_test_case(run);
    for r in results {
        let found = format!("found {}", r.value);
        let status = if r.pass && failures.is_empty() {
            TestCaseStatus::success()
        } else if r.pass {
            failed(format!("{found}, but the run failed"))
        } else {
            failed(found.clone())
        };
        let mut case = TestCase::new(r.check.as_str(), status);
        case.set_classname(suite).set_system_out(found);
        s.add_test_case(case);
    }
    let mut report = Report::new(suite);
    report.set_time(time).add_test_suite(s);
    report.to_string().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn shape() -> Value {
        json!({
            "sample_gaps": 0,
            "round_trip_ns": {"p50": 0, "p99_9": 0},
            "verdict": {"class": "stable", "bounded": true, "settle_time": null},
            "swaps": [{"handover_ms": 0.0}],
        })
    }

    #[test]
    fn checks_parse_against_the_summary_shape() {
        let s = shape();
        assert!(Check::parse("round_trip_ns.p99_9 <= 50000", &s).is_ok());
        assert!(Check::parse("verdict.class == limit-cycle", &s).is_ok());
        assert!(Check::parse("swaps.*.handover_ms<200", &s).is_ok());
        let e = |t: &str| Check::parse(t, &s).unwrap_err();
        assert!(
            e("round_trip_ns.p98 < 1").contains("round_trip_ns has no 'p98' (known: p50, p99_9)")
        );
        assert!(e("sample_gaps 0").contains("expected PATH OP VALUE"));
        assert!(e("sample_gaps == none").contains("is a number"));
        assert!(e("verdict.class < stable").contains("only == or !="));
        assert!(e("verdict <= 1").contains("not a single figure"));
        assert!(e("verdict.bounded == yes").contains("true or false"));
        assert!(e("verdict.class == 3").contains("is a word"));
        assert!(e("== 3").contains("expected PATH OP VALUE"));
    }

    #[test]
    fn checks_judge_figures_lists_and_missing_values() {
        let s = shape();
        let run = json!({
            "sample_gaps": 2,
            "round_trip_ns": {"p50": 1800, "p99_9": 61000},
            "verdict": {"class": "stable", "bounded": true, "settle_time": null},
            "swaps": [{"handover_ms": 20.5}, {"handover_ms": 250.0}, {"handover_ms": 30.0}],
        });
        let j = |t: &str| Check::parse(t, &s).unwrap().judge(&run);
        assert!(j("round_trip_ns.p50 <= 2000").pass);
        assert!(!j("round_trip_ns.p99_9 <= 50000").pass);
        assert_eq!(j("round_trip_ns.p99_9 <= 50000").value, json!(61000));
        assert!(!j("sample_gaps == 0").pass);
        assert!(j("verdict.class == stable").pass && !j("verdict.class != stable").pass);
        assert!(j("verdict.bounded == true").pass);
        // A run that never settled meets no bound on its settling time.
        assert!(!j("verdict.settle_time < 5").pass && j("verdict.settle_time == null").pass);
        let w = j("swaps.*.handover_ms < 200");
        assert!(!w.pass);
        assert_eq!((w.value, w.elements), (json!(250.0), Some(3)));
        assert!(j("swaps.*.handover_ms < 300").pass);
        let none =
            Check::parse("swaps.*.handover_ms < 300", &s).unwrap().judge(&json!({"swaps": []}));
        assert!(!none.pass, "a check on an empty list fails");
    }

    #[test]
    fn junit_has_the_run_and_every_check_with_its_value() {
        let s = shape();
        let run = json!({"sample_gaps": 1, "round_trip_ns": {"p50": 1, "p99_9": 1}});
        let r: Vec<CheckResult> = ["sample_gaps == 0", "round_trip_ns.p50 < 5"]
            .iter()
            .map(|t| Check::parse(t, &s).unwrap().judge(&run))
            .collect();
        let x = junit("paper_2Hz", &[], &r, 1.5);
        assert!(x.contains("tests=\"3\"") && x.contains("failures=\"1\""), "{x}");
        assert!(x.contains("name=\"round_trip_ns.p50 &lt; 5\""), "{x}");
        assert!(x.contains("<failure message=\"found 1\""), "{x}");
        assert!(x.contains("<system-out>found 1</system-out>"), "{x}");
        assert!(
            x.contains("<testcase name=\"run\" classname=\"paper_2Hz\" time=\"1.500\"/>"),
            "{x}"
        );
        // A failed run fails its "run" case and every check, even those whose figure passed.
        let x = junit("paper_2Hz", &["no sample arrived".into()], &r, 0.0);
        assert!(x.contains("failures=\"3\""), "{x}");
        assert!(x.contains("message=\"no sample arrived\""), "{x}");
        assert!(x.contains("found 1, but the run failed"), "{x}");
    }
}
