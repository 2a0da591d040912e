//! The plant's iceoryx2 ports (QoS is stated where each service is created:
//! shm_schema::services) and its one publish path.

use super::handshake::Presence;
use super::watchdog::Applied;
use super::RunStats;
use crate::inject::{Injector, Observed};
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;
use rig_vocab::{Placement, RigError};
use shm_schema::origin::{publisher_pids, subscriber_pids};
use shm_schema::{
    flags, now_ns, refusal, CellReset, ControlReply, CtrlCommand, MonitorAck, PlantSample, Rig,
    RigControl, RigInfo, SignalTable, Signals, MAX_OUTPUTS,
};

type Ipc = ipc::Service;
type SampleService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, PlantSample, ()>;
type CommandService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, CtrlCommand, ()>;
type ControlService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, RigControl, ()>;
type EventService = iceoryx2::service::port_factory::event::PortFactory<Ipc>;
type ResetService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, CellReset, ()>;

fn ipc_err(what: &str, e: impl std::fmt::Debug) -> RigError {
    RigError::run(format!("iceoryx2: {what}: {e:?}"))
}

pub struct Ports {
    /// The node: it lives as long as its ports.
    _rig: Rig,
    info: iceoryx2::port::publisher::Publisher<Ipc, RigInfo, ()>,
    signals: iceoryx2::port::publisher::Publisher<Ipc, SignalTable, ()>,
    pub samples: SampleService,
    publisher: iceoryx2::port::publisher::Publisher<Ipc, PlantSample, ()>,
    /// Looked up for the process behind a command's or a control's publisher.
    pub command_service: CommandService,
    pub commands: iceoryx2::port::subscriber::Subscriber<Ipc, CtrlCommand, ()>,
    pub control_service: ControlService,
    pub controls: iceoryx2::port::subscriber::Subscriber<Ipc, RigControl, ()>,
    replies: iceoryx2::port::publisher::Publisher<Ipc, ControlReply, ()>,
    /// The next cell, for a plant that serves cells back to back.
    pub reset_service: ResetService,
    pub resets: iceoryx2::port::subscriber::Subscriber<Ipc, CellReset, ()>,
    ready_service: EventService,
    ready: iceoryx2::port::notifier::Notifier<Ipc>,
    /// Whether a controller sleeps in a WaitSet on `plant/sample-ready`.
    listened: bool,
    /// How far the monitor has read the loop, and what there is to read: samples published
    /// and commands received since the plant joined (`hold_for_monitor`).
    ack_service: AckService,
    acks: iceoryx2::port::subscriber::Subscriber<Ipc, MonitorAck, ()>,
    acked: MonitorAck,
    pub published: u64,
    pub commands_received: u64,
    /// The plant's inputs: what every sample's `u_applied` holds.
    n_u: u32,
}

type AckService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, MonitorAck, ()>;

impl Ports {
    /// Joins rig `instance` as its plant and, once every port is there, announces its
    /// `signals` and then `info` (both with history, for late subscribers): a process that has
    /// the info finds the signals and the plant's ports made, so none is created while a
    /// peer's is.
    pub fn open(instance: &str, info: RigInfo, signals: &Signals) -> Result<Self, RigError> {
        let rig = Rig::new(instance, "plant")?;
        rig.clean_stale();
        let samples = rig.samples()?;
        let publisher =
            samples.publisher_builder().create().map_err(|e| ipc_err("publisher", e))?;
        let command_service = rig.commands()?;
        let commands =
            command_service.subscriber_builder().create().map_err(|e| ipc_err("subscriber", e))?;
        let control_service = rig.control()?;
        let controls = control_service
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err("control subscriber", e))?;
        let replies = rig
            .control_replies()?
            .publisher_builder()
            .create()
            .map_err(|e| ipc_err("control reply publisher", e))?;
        let reset_service = rig.resets()?;
        let resets = reset_service
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err("reset subscriber", e))?;
        // Wakes controllers that sleep in a WaitSet (ctrl-proc --wait event).
        let ready_service = rig.sample_ready()?;
        let ready =
            ready_service.notifier_builder().create().map_err(|e| ipc_err("notifier", e))?;
        let ack_service = rig.acks()?;
        let acks =
            ack_service.subscriber_builder().create().map_err(|e| ipc_err("ack subscriber", e))?;
        let n_u = signals.inputs.len() as u32;
        let signals = rig.publish_signals(signals)?;
        let info = rig.publish_info(info)?;
        Ok(Self {
            _rig: rig,
            info,
            signals,
            samples,
            publisher,
            command_service,
            commands,
            control_service,
            controls,
            replies,
            reset_service,
            resets,
            ready_service,
            ready,
            listened: false,
            ack_service,
            acks,
            acked: MonitorAck::default(),
            published: 0,
            commands_received: 0,
            n_u,
        })
    }

    /// Lockstep with a monitor: holds the next sample while the monitor is more than
    /// ACK_SLACK samples or commands behind, so that its buffers (MONITOR_BUFFER) never
    /// overflow and its record stays whole however long it is descheduled. The newest ack is
    /// read only when the last one known is that far behind: once every ACK_SLACK samples
    /// when the monitor keeps up. A monitor that stops acknowledging for `limit` (or a rig
    /// without one on monitor/ack) lets the loop go on; what it then misses it reports.
    /// Returns how many times the loop was held.
    pub fn hold_for_monitor(&mut self, limit: std::time::Duration) -> u64 {
        use shm_schema::services::ACK_SLACK;
        let behind = |p: &Self| {
            p.published.saturating_sub(p.acked.samples) > ACK_SLACK
                || p.commands_received.saturating_sub(p.acked.commands) > ACK_SLACK
        };
        if !behind(self) {
            return 0;
        }
        if self.ack_service.dynamic_config().number_of_publishers() == 0 {
            return 0;
        }
        let start = std::time::Instant::now();
        let mut held = 0;
        loop {
            while let Ok(Some(a)) = self.acks.receive() {
                self.acked = *a;
            }
            if !behind(self) {
                return held;
            }
            if start.elapsed() > limit {
                // A monitor that stopped acknowledging: go on, and count from here, so that
                // the loop is not held again until it is ACK_SLACK further on.
                self.acked =
                    MonitorAck { samples: self.published, commands: self.commands_received };
                return held;
            }
            held = 1;
            std::thread::sleep(std::time::Duration::from_micros(50));
        }
    }

    /// Answers a control: applied from the period starting at `t`, or refused for `reason`.
    pub fn reply(&self, control: RigControl, reason: u32, t: f64) {
        let accepted = u32::from(reason == refusal::NONE);
        let _ = self.replies.send_copy(ControlReply { control, accepted, reason, t });
    }

    /// Who is on the loop's services (the handshake's view; allocates, not per sample).
    pub fn presence(&self) -> Presence {
        Presence {
            sample_subscribers: subscriber_pids(&self.samples),
            command_publishers: publisher_pids(&self.command_service),
            command_subscribers: subscriber_pids(&self.command_service),
        }
    }

    /// Delivers the rig info to subscribers that joined since, and looks up whether anyone
    /// listens for the sample-ready event. Done with the info's delivery, not per sample: the
    /// polling controllers then pay nothing for the event in round trip.
    pub fn greet_late_joiners(&mut self) {
        let _ = self.signals.update_connections();
        let _ = self.info.update_connections();
        self.listened = self.ready_service.dynamic_config().number_of_listeners() > 0;
    }

    /// Publishes sample `k` at time `t` of outputs `y` (as they are) and `o` (as the
    /// controller sees them), with the inputs `a` applied over the period that ended at it;
    /// returns its publish stamp.
    #[allow(clippy::too_many_arguments)]
    pub fn publish(
        &mut self,
        (k, t): (u64, f64),
        y: &[f64],
        o: &Observed,
        inj: &Injector,
        flags_: u32,
        a: &Applied,
        st: &RunStats,
        wake_ns: i64,
    ) -> Result<u64, RigError> {
        let flags_ = if o.dropout { flags_ | flags::DROPOUT } else { flags_ };
        let n_y = y.len().min(MAX_OUTPUTS);
        let mut msg = PlantSample {
            seq: k,
            flags: flags_,
            faults: o.faults,
            t,
            t_pub_ns: 0,
            u_seq: a.seq,
            wake_latency_ns: wake_ns,
            round_trip_ns: a.rtt,
            overruns: st.overruns,
            watchdog_events: st.watchdog_events,
            rejected_commands: st.rejected,
            late_commands: st.late,
            foreign_commands: st.foreign,
            tau_meas: inj.tau(Placement::Measurement, t),
            tau_cmd: inj.tau(Placement::Command, t),
            n_y: n_y as u32,
            n_u: self.n_u,
            u_applied: a.u,
            y: [0.0; MAX_OUTPUTS],
            y_true: [0.0; MAX_OUTPUTS],
        };
        msg.y[..n_y].copy_from_slice(&o.y.as_slice()[..n_y]);
        msg.y_true[..n_y].copy_from_slice(&y[..n_y]);
        let sample = self.publisher.loan_uninit().map_err(|e| ipc_err("loan", e))?;
        // Stamped as late as possible: the round trip starts here.
        let t_pub = now_ns();
        let sample = sample.write_payload(PlantSample { t_pub_ns: t_pub, ..msg });
        sample.send().map_err(|e| ipc_err("send", e))?;
        self.published += 1;
        if self.listened {
            let _ = self.ready.notify();
        }
        Ok(t_pub)
    }
}
