//! Where a controller runs when it is not on the plant's host: the endpoint of the bridge
//! agent there (docs/protocol.md, "A controller on another host").

/// The agent's default port (Zenoh's).
pub const DEFAULT_PORT: u16 = 7447;

/// A bridge endpoint, `HOST:PORT` or `tcp/HOST:PORT`, as the Zenoh locator `tcp/HOST:PORT`.
pub fn endpoint(s: &str) -> Result<String, String> {
    let e = if s.contains('/') { s.to_string() } else { format!("tcp/{s}") };
    let addr = e.strip_prefix("tcp/").ok_or_else(|| format!("`{s}`: only tcp/ endpoints"))?;
    match addr.rsplit_once(':') {
        Some((host, port)) if !host.is_empty() && port.parse::<u16>().is_ok() => Ok(e),
        _ => Err(format!("`{s}`: expected HOST:PORT or tcp/HOST:PORT")),
    }
}

#[cfg(test)]
mod tests {
    use super::endpoint;

    #[test]
    fn endpoints_are_host_and_port_over_tcp() {
        assert_eq!(endpoint("10.0.0.2:7447").unwrap(), "tcp/10.0.0.2:7447");
        assert_eq!(endpoint("tcp/[::1]:7447").unwrap(), "tcp/[::1]:7447");
        for bad in ["10.0.0.2", "udp/10.0.0.2:7447", ":7447", "host:port", "tcp/h:99999"] {
            assert!(endpoint(bad).is_err(), "{bad}");
        }
    }
}
