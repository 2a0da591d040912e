//! Two hosts on one machine: two network namespaces joined by a veth pair, made by the test
//! (as root, which CI is) and removed when it ends. iceoryx2 is shared memory and does not
//! see namespaces, so the two ends use rig instances of their own (the bridge agent names
//! its own); only the bridge's Zenoh traffic crosses the veth pair.

use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

pub struct NetPair {
    /// The plant's host and the controller's.
    pub plant_ns: String,
    pub ctrl_ns: String,
    pub ctrl_ip: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr).trim()))
    }
}

impl NetPair {
    /// A fresh pair, or why one cannot be made here (not root, no `ip`).
    pub fn new() -> Result<Self, String> {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let tag = format!("{}{n}", std::process::id() % 100_000);
        let subnet = (std::process::id() * 8 + n) % 250 + 1;
        let (a, b) = (format!("hilp{tag}"), format!("hilc{tag}"));
        let (va, vb) = (format!("vp{tag}"), format!("vc{tag}"));
        let (ip_a, ip_b) = (format!("10.77.{subnet}.1"), format!("10.77.{subnet}.2"));
        let pair = NetPair { plant_ns: a.clone(), ctrl_ns: b.clone(), ctrl_ip: ip_b.clone() };
        ip(&["netns", "add", &a])?;
        ip(&["netns", "add", &b])?;
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        ip(&["link", "set", &va, "netns", &a])?;
        ip(&["link", "set", &vb, "netns", &b])?;
        for (ns, dev, addr) in [(&a, &va, &ip_a), (&b, &vb, &ip_b)] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(pair)
    }

    /// `program args` in namespace `ns`.
    pub fn command(&self, ns: &str, program: &std::path::Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(program);
        c
    }

    /// The agent's endpoint in the controller's namespace.
    pub fn endpoint(&self, port: u16) -> String {
        format!("{}:{port}", self.ctrl_ip)
    }
}

impl Drop for NetPair {
    fn drop(&mut self) {
        // The veth pair goes with its namespaces.
        let _ = ip(&["netns", "del", &self.plant_ns]);
        let _ = ip(&["netns", "del", &self.ctrl_ns]);
    }
}
