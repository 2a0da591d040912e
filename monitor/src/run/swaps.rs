//! Swaps during a run: the scenario's plan and `monitor swap` requests become [`SwapOrder`]s,
//! each carried out by stopping the controller in charge and starting its successor while the
//! plant's watchdog holds the loop (crate::swap records and measures them).

use super::children::{Children, Launch};
use crate::swap::{self, SwapPlan, SwapRecord};
use shm_schema::services::Census;
use shm_schema::{now_ns, CtrlCommand, Rig, SwapRequest};
use std::time::{Duration, Instant};

/// One swap to carry out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SwapOrder {
    /// SIGKILL the controller in charge (else SIGTERM: it finishes its answer).
    pub kill: bool,
    /// The successor's command line.
    pub command: Vec<String>,
    /// From `monitor swap` rather than the scenario's plan.
    pub live: bool,
    /// The `monitor swap` request to answer.
    pub request: Option<u32>,
}

/// What the watch does next about swaps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Next {
    Swap(SwapOrder),
    /// A `monitor swap` request refused, and why.
    Refuse {
        request: u32,
        why: String,
    },
}

/// Whether the plan's next swap is due: `planned` swaps of it done so far, `since_first` the
/// time since the run's first command (None before it). A planned swap waits for the last
/// successor's first answer, so that each is a whole handover even when a start is slow (a
/// loaded machine: up to 130 ms seen); the plan's times are absolute, so later swaps catch up.
pub fn plan_due(
    plan: &SwapPlan,
    planned: u32,
    since_first: Option<Duration>,
    run_done: bool,
    successor_pending: bool,
) -> bool {
    let Some(t) = since_first else { return false };
    let due = plan.first + plan.every * planned as f64;
    planned < plan.count && !run_done && !successor_pending && t.as_secs_f64() >= due
}

/// The order a `monitor swap` request makes: its command line, or the scenario's successor.
/// A command line is permitted only when it is one the scenario names (`permitted`), unless
/// the monitor was started with --allow-any-swap: anyone who can publish on the rig's swap
/// service could otherwise make the monitor run any program.
pub fn order_of(
    r: &SwapRequest,
    default_command: &[String],
    permitted: &[Vec<String>],
    any: bool,
) -> Next {
    let args = r.args();
    let canonical = canonical_args(&args);
    let named = permitted.iter().any(|p| canonical_args(p) == canonical);
    if !args.is_empty() && !any && !named {
        let list: Vec<String> = permitted.iter().map(|p| format!("'{}'", p.join(" "))).collect();
        return Next::Refuse {
            request: r.request,
            why: format!(
                "'{}' is not a controller the scenario names (controller.command, [swap].to, \
                 swap_to: {}); start the monitor with --allow-any-swap to permit any",
                args.join(" "),
                list.join(", ")
            ),
        };
    }
    Next::Swap(SwapOrder {
        kill: r.kill != 0,
        command: if args.is_empty() { default_command.to_vec() } else { args },
        live: true,
        request: Some(r.request),
    })
}

/// A command line with every argument that names an existing file or folder made absolute
/// and canonical: the same controller is the same however its path was typed (relative to
/// where the monitor or the requester runs, through `..` or a link).
fn canonical_args(args: &[String]) -> Vec<String> {
    args.iter()
        .map(|a| std::fs::canonicalize(a).map_or_else(|_| a.clone(), |p| p.display().to_string()))
        .collect()
}

/// The swaps of one run so far.
pub struct Swaps {
    pub plan: Option<SwapPlan>,
    /// The successor's command line when the plan or a request names none.
    pub successor: Vec<String>,
    /// The command lines a `monitor swap --to` may start, and whether any may.
    pub permitted: Vec<Vec<String>>,
    pub any: bool,
    /// The plant's fallback (recorded with each swap).
    pub fallback: String,
    pub records: Vec<SwapRecord>,
    pub census_start: Option<Census>,
    pub census_end: Option<Census>,
    census_due: Option<Instant>,
    pub error: Option<String>,
    /// The spawn time of a successor that has not answered yet.
    successor_spawned_ns: Option<u64>,
}

impl Swaps {
    pub fn new(
        plan: Option<SwapPlan>,
        successor: Vec<String>,
        permitted: Vec<Vec<String>>,
        any: bool,
        fallback: String,
    ) -> Self {
        Self {
            plan,
            successor,
            permitted,
            any,
            fallback,
            records: Vec::new(),
            census_start: None,
            census_end: None,
            census_due: None,
            error: None,
            successor_spawned_ns: None,
        }
    }

    /// A command the monitor saw: a successor's first answer ends its pending state.
    pub fn saw(&mut self, c: &CtrlCommand) {
        if self.successor_spawned_ns.is_some_and(|t| c.t_pub_ns > t) {
            self.successor_spawned_ns = None;
        }
    }

    /// The next swap to carry out, if any: the plan's when due, else a live request.
    pub fn next(
        &self,
        first_cmd_at: Option<Instant>,
        run_done: bool,
        request: impl FnOnce() -> Option<SwapRequest>,
    ) -> Option<Next> {
        if let Some(plan) = &self.plan {
            let planned = self.records.iter().filter(|w| !w.live).count() as u32;
            let since = first_cmd_at.map(|t| t.elapsed());
            if plan_due(plan, planned, since, run_done, self.successor_spawned_ns.is_some()) {
                return Some(Next::Swap(SwapOrder {
                    kill: plan.kill,
                    command: self.successor.clone(),
                    live: false,
                    request: None,
                }));
            }
        }
        request().map(|r| order_of(&r, &self.successor, &self.permitted, self.any))
    }

    /// Stops the controller in charge and starts the order's successor in its place; returns
    /// the successor's process, or why it could not start. `stopped` runs between the two
    /// (the watch drains the stopped controller's last commands there). What the stopped
    /// controller left in shared memory is the caller's to clean, after that drain (cleaning
    /// removes what is still waiting).
    pub fn execute(
        &mut self,
        o: SwapOrder,
        kids: &mut Children,
        launch: &Launch,
        rig: &Rig,
        stopped: impl FnOnce(),
    ) -> Result<u32, String> {
        if self.census_start.is_none() {
            self.census_start = Some(rig.census());
        }
        let n = self.records.len() as u32 + 1;
        let mut w = swap::begin(n, o.kill, o.live, kids.ctrl.id(), &self.fallback);
        w.old_exit = swap::stop(&mut kids.ctrl, o.kill);
        // Before the successor starts: its start cleans dead nodes, and with them what the
        // stopped controller sent and nobody has taken yet.
        stopped();
        w.t_spawn_ns = now_ns();
        let successor = match launch.spawn(&o.command, "swap", "controller.log") {
            Ok(c) => {
                kids.ctrl = c;
                w.new_pid = kids.ctrl.id();
                kids.ctrl_exit = None;
                self.successor_spawned_ns = Some(w.t_spawn_ns);
                Ok(w.new_pid)
            }
            Err(e) => {
                self.error = Some(e.msg.clone());
                kids.ctrl_exit = Some(-1);
                Err(e.msg)
            }
        };
        self.records.push(w);
        self.census_due = Some(Instant::now() + Duration::from_millis(500));
        successor
    }

    /// The rig's census 0.5 s after the last swap, while the run goes on.
    pub fn census_if_due(&mut self, rig: &Rig, run_done: bool) {
        if self.census_due.is_some_and(|t| Instant::now() >= t) && !run_done {
            self.census_end = Some(rig.census());
            self.census_due = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> SwapPlan {
        SwapPlan { first: 0.5, every: 0.1, count: 3, kill: true, to: None }
    }

    #[test]
    fn the_plan_is_due_on_its_clock_from_the_first_command() {
        let s = |ms| Some(Duration::from_millis(ms));
        assert!(!plan_due(&plan(), 0, None, false, false), "before the first command");
        assert!(!plan_due(&plan(), 0, s(499), false, false));
        assert!(plan_due(&plan(), 0, s(500), false, false));
        assert!(!plan_due(&plan(), 1, s(599), false, false));
        assert!(plan_due(&plan(), 1, s(600), false, false));
        assert!(!plan_due(&plan(), 3, s(10_000), false, false), "all done");
        assert!(!plan_due(&plan(), 0, s(500), true, false), "run over");
    }

    #[test]
    fn a_planned_swap_waits_for_the_last_successor_and_then_catches_up() {
        let s = Some(Duration::from_millis(750));
        assert!(!plan_due(&plan(), 1, s, false, true));
        assert!(plan_due(&plan(), 1, s, false, false));
        assert!(plan_due(&plan(), 2, s, false, false), "the next is overdue too");
    }

    #[test]
    fn a_request_without_a_command_swaps_to_the_scenarios_successor() {
        let default = vec!["ctrl".to_string()];
        let r = SwapRequest::new(false, &[], 5).unwrap();
        let order =
            |kill, command| Next::Swap(SwapOrder { kill, command, live: true, request: Some(5) });
        assert_eq!(order_of(&r, &default, &[], false), order(false, default.clone()));
        let to = vec!["/bin/other".to_string(), "--x".into()];
        let r = SwapRequest::new(true, &to, 5).unwrap();
        let named = vec![to.clone()];
        assert_eq!(order_of(&r, &default, &named, false), order(true, to.clone()));
        assert_eq!(order_of(&r, &default, &[], true), order(true, to.clone()), "any permitted");
    }

    #[test]
    fn a_command_line_the_scenario_does_not_name_is_refused() {
        let r = SwapRequest::new(false, &["id".to_string()], 9).unwrap();
        match order_of(&r, &["ctrl".to_string()], &[vec!["ctrl".to_string()]], false) {
            Next::Refuse { request, why } => {
                assert_eq!(request, 9);
                assert!(why.contains("'id' is not a controller the scenario names"), "{why}");
                assert!(why.contains("'ctrl'"), "the refusal lists what is permitted: {why}");
            }
            n => panic!("{n:?}"),
        }
    }

    /// The controller the scenario names is the same however the request types its path.
    #[test]
    fn a_named_controller_is_permitted_however_its_path_is_typed() {
        let here = std::env::current_dir().unwrap();
        let bin = here.join("src").display().to_string();
        let name = here.file_name().unwrap().to_str().unwrap();
        let winding = format!("{}/../{name}/src", here.display());
        let r = SwapRequest::new(false, &[winding.clone(), "--x".into()], 3).unwrap();
        let named = vec![vec![bin, "--x".to_string()]];
        match order_of(&r, &[], &named, false) {
            Next::Swap(o) => assert_eq!(o.command[0], winding, "runs what was asked"),
            n => panic!("{n:?}"),
        }
    }
}
