//! A bare iceoryx2 ping-pong between two processes with the rig's own services and payloads
//! (PlantSample out, CtrlCommand back), no model and no law: the baseline that the rig's
//! sensor-to-actuator round trip is compared with (benches/rig.rs).

use crate::stats::{Figure, Percentiles};
use rig_vocab::RigError;
use shm_schema::os::{sleep_until, Timer};
use shm_schema::{now_ns, CtrlCommand, PlantSample, Rig};
use std::process::Command;
use std::time::{Duration, Instant};

fn e(what: &str, x: impl std::fmt::Debug) -> RigError {
    RigError::run(format!("iceoryx2: {what}: {x:?}"))
}

fn blank_sample(seq: u64) -> PlantSample {
    PlantSample { seq, ..Default::default() }
}

/// The pong side: answer every sample until `n` have been answered.
pub fn pong(instance: &str, n: u64) -> Result<(), RigError> {
    let rig = Rig::new(instance, "pong")?;
    let sub = rig.samples()?.subscriber_builder().create().map_err(|x| e("sub", x))?;
    let publ = rig.commands()?.publisher_builder().create().map_err(|x| e("pub", x))?;
    let mut answered = 0;
    let mut last = Instant::now();
    while answered < n {
        if let Some(s) = sub.receive().map_err(|x| e("receive", x))? {
            let seq = s.seq;
            drop(s);
            let c = CtrlCommand {
                answers_seq: seq,
                t_recv_ns: 0,
                t_pub_ns: 0,
                exec_ns: 0,
                controller: [0; 16],
                n_u: 1,
                _pad: 0,
                u: Default::default(),
            };
            publ.send_copy(c).map_err(|x| e("send", x))?;
            answered += 1;
            last = Instant::now();
        } else if last.elapsed() > Duration::from_secs(10) {
            return Err(RigError::run("pong: ping is gone"));
        } else {
            std::hint::spin_loop();
        }
    }
    Ok(())
}

/// What `ping` runs: `n` timed round trips after `warmup`, the cores of both sides, and, with
/// `rate_hz`, pings that start on absolute deadlines met with `timer` (as plant-proc --timer),
/// so that the baseline sleeps between round trips as the plant does (without it, pings run
/// back to back); `fifo` and `mlock` give the ping side the plant's scheduling.
#[derive(Debug, Clone)]
pub struct PingConfig {
    pub n: u64,
    pub warmup: u64,
    pub cpu_ping: Option<usize>,
    pub cpu_pong: Option<usize>,
    pub rate_hz: Option<f64>,
    pub timer: Timer,
    pub fifo: Option<i32>,
    pub mlock: bool,
}

/// The ping side: starts the pong process, then times the round trips.
pub fn ping(cfg: &PingConfig) -> Result<Percentiles, RigError> {
    let PingConfig { n, warmup, cpu_ping, cpu_pong, rate_hz, timer, fifo, mlock } = cfg.clone();
    let instance = format!("pp{}", std::process::id());
    let rig = Rig::new(&instance, "ping")?;
    let samples = rig.samples()?;
    let publ = samples.publisher_builder().create().map_err(|x| e("pub", x))?;
    let sub = rig.commands()?.subscriber_builder().create().map_err(|x| e("sub", x))?;
    let exe = std::env::current_exe().map_err(|x| RigError::run(x.to_string()))?;
    let mut args = vec![
        "pong".to_string(),
        "--instance".into(),
        instance.clone(),
        "--n".into(),
        (n + warmup).to_string(),
    ];
    if let Some(c) = cpu_pong {
        args.extend(["--cpu".into(), c.to_string()]);
    }
    let mut child =
        Command::new(exe).args(&args).spawn().map_err(|x| RigError::run(format!("pong: {x}")))?;
    // After the spawn: the pong must not inherit the ping's core or priority.
    shm_schema::os::pin(cpu_ping, "ping");
    shm_schema::os::realtime(fifo, mlock, "ping");
    use iceoryx2::prelude::PortFactory as _;
    let start = Instant::now();
    while samples.dynamic_config().number_of_subscribers() < 1 {
        if start.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            return Err(RigError::run("pong did not connect"));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut fig = Figure::default();
    let period_ns = rate_hz.map(|r| (1e9 / r).round() as u64);
    let mut deadline = now_ns();
    for seq in 0..n + warmup {
        if let Some(p) = period_ns {
            deadline += p;
            sleep_until(deadline, timer);
        }
        let s = publ.loan_uninit().map_err(|x| e("loan", x))?;
        // Stamped where the plant stamps t_pub_ns: after the loan, before the payload write.
        let t0 = now_ns();
        s.write_payload(blank_sample(seq)).send().map_err(|x| e("send", x))?;
        loop {
            if let Some(c) = sub.receive().map_err(|x| e("receive", x))? {
                if c.answers_seq == seq {
                    break;
                }
            }
            std::hint::spin_loop();
        }
        if seq >= warmup {
            fig.record(now_ns() - t0);
        }
    }
    let _ = child.wait();
    Ok(fig.percentiles())
}
