//! The bridge's two hosts for a test: the namespaces (or why not) and the agent.

use super::netns::NetPair;
use std::process::{Child, Command, Stdio};

/// The namespaces, or None after saying why they cannot be made here.
pub fn net(test: &str) -> Option<NetPair> {
    match NetPair::new() {
        Ok(n) => Some(n),
        Err(why) => {
            eprintln!("{test}: SKIPPED, cannot make two network namespaces here: {why}");
            None
        }
    }
}

/// `rig-bridge serve` in the controller's namespace (with `extra` flags), ended when dropped.
pub struct Agent(Child);

impl Agent {
    pub fn start(net: &NetPair) -> Self {
        Self::start_with(net, &[])
    }

    pub fn start_with(net: &NetPair, extra: &[&str]) -> Self {
        let child = net
            .command(&net.ctrl_ns, &super::bin("rig-bridge"))
            .args(["serve", "--listen", &net.endpoint(7447)])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        Agent(child)
    }
}

impl Drop for Agent {
    fn drop(&mut self) {
        // SIGTERM: the agent ends the controllers it started.
        let _ = Command::new("kill").args(["-TERM", &self.0.id().to_string()]).status();
        let _ = self.0.wait();
    }
}
