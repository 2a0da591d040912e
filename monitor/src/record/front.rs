//! The live view's front door: a TCP relay in front of the Foxglove SDK's WebSocket server
//! that also lets in clients speaking the older subprotocol name.
//!
//! The SDK negotiates `foxglove.sdk.v1` (and `.v1.1`) only, and answers HTTP 400 to a client
//! that offers just `foxglove.websocket.v1`, the name Lichtblick, PlotJuggler and older
//! Foxglove clients (and the npm `@foxglove/ws-protocol` client) use for the same protocol.
//! The front reads each connection's HTTP upgrade request, offers the server
//! `foxglove.sdk.v1` in that client's place, names the client's subprotocol back in the
//! server's answer, and from then on relays bytes both ways untouched. Clients that speak the
//! SDK's names pass as they came. The rewriting is two pure functions, unit-tested.

use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// The subprotocol name of the Foxglove WebSocket protocol before the SDK renamed it.
pub const LEGACY: &str = "foxglove.websocket.v1";
/// The SDK's name of the same protocol.
pub const SDK: &str = "foxglove.sdk.v1";

/// The longest HTTP head the front reads.
const MAX_HEAD: usize = 16 * 1024;

/// The front, listening; dropping it stops accepting (connections open relay to their end).
pub struct Front {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    accept: Option<JoinHandle<()>>,
}

impl Front {
    /// Relays every connection `listener` accepts to the server at `backend`.
    pub fn serve(listener: TcpListener, backend: SocketAddr) -> io::Result<Self> {
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = stop.clone();
        let accept = std::thread::Builder::new().name("live-front".into()).spawn(move || {
            for client in listener.incoming() {
                if stopped.load(Ordering::Relaxed) {
                    break;
                }
                if let Ok(client) = client {
                    let _ = std::thread::Builder::new()
                        .name("live-relay".into())
                        .spawn(move || relay(client, backend));
                }
            }
        })?;
        Ok(Self { addr, stop, accept: Some(accept) })
    }

    /// Where it listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for Front {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // The accept loop wakes for one more connection, sees the flag and ends.
        let _ = TcpStream::connect(self.addr);
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

/// One client: its upgrade request rewritten to the server, the server's answer rewritten
/// back, then bytes both ways until either side closes.
fn relay(mut client: TcpStream, backend: SocketAddr) {
    let _ = client.set_nodelay(true);
    let Ok((head, rest)) = read_head(&mut client) else { return };
    let (request, legacy) = offer_sdk(&head);
    let Ok(mut server) = TcpStream::connect(backend) else { return };
    let _ = server.set_nodelay(true);
    if server.write_all(request.as_bytes()).and_then(|_| server.write_all(&rest)).is_err() {
        return;
    }
    let Ok((answer, rest)) = read_head(&mut server) else { return };
    let answer = if legacy { name_legacy(&answer) } else { answer };
    if client.write_all(answer.as_bytes()).and_then(|_| client.write_all(&rest)).is_err() {
        return;
    }
    let (Ok(mut c2), Ok(mut s2)) = (client.try_clone(), server.try_clone()) else { return };
    let up = std::thread::spawn(move || {
        let _ = io::copy(&mut c2, &mut s2);
        let _ = s2.shutdown(Shutdown::Write);
    });
    let _ = io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Write);
    let _ = up.join();
}

/// The HTTP head of a stream (through the blank line) and whatever bytes came after it.
fn read_head(s: &mut TcpStream) -> io::Result<(String, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        let n = s.read(&mut chunk)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((String::from_utf8_lossy(&buf).into_owned(), rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(io::ErrorKind::InvalidData.into());
        }
    }
}

/// Whether an HTTP header line is `Sec-WebSocket-Protocol` (any case), and its value.
fn protocol_value(line: &str) -> Option<&str> {
    let (name, value) = line.split_once(':')?;
    name.trim().eq_ignore_ascii_case("sec-websocket-protocol").then_some(value)
}

/// A client's upgrade request as the server takes it: where it offers the legacy name and
/// none of the SDK's, the SDK's name instead. Returns the request and whether it was the
/// legacy one.
pub fn offer_sdk(head: &str) -> (String, bool) {
    let offered: Vec<String> = head
        .split("\r\n")
        .filter_map(protocol_value)
        .flat_map(|v| v.split(','))
        .map(|p| p.trim().to_string())
        .collect();
    let sdk = offered.iter().any(|p| p.starts_with("foxglove.sdk."));
    if sdk || !offered.iter().any(|p| p == LEGACY) {
        return (head.to_string(), false);
    }
    let lines: Vec<String> = head
        .split("\r\n")
        .map(|l| match protocol_value(l) {
            Some(_) => format!("Sec-WebSocket-Protocol: {SDK}"),
            None => l.to_string(),
        })
        .collect();
    (lines.join("\r\n"), true)
}

/// The server's answer to a legacy client: the subprotocol it chose named as that client
/// asked for it.
pub fn name_legacy(head: &str) -> String {
    head.split("\r\n")
        .map(|l| match protocol_value(l) {
            Some(v) if v.trim() == SDK => format!("Sec-WebSocket-Protocol: {LEGACY}"),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\r\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    const LEGACY_REQ: &str = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n\
        sec-websocket-protocol: foxglove.websocket.v1\r\nSec-WebSocket-Key: k\r\n\r\n";

    /// The legacy name is offered as the SDK's, and the answer names it back; every other
    /// line, and a client speaking the SDK's names, passes untouched.
    #[test]
    fn the_legacy_subprotocol_is_translated_both_ways() {
        let (req, legacy) = offer_sdk(LEGACY_REQ);
        assert!(legacy);
        assert!(req.contains("\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n"), "{req}");
        assert!(req.contains("Sec-WebSocket-Key: k\r\n\r\n") && !req.contains(LEGACY), "{req}");
        let answer = "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n\
                      Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n";
        let back = name_legacy(answer);
        assert!(back.contains("Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"), "{back}");
        assert!(back.starts_with("HTTP/1.1 101"), "{back}");
        for modern in [
            LEGACY_REQ.replace(LEGACY, "foxglove.sdk.v1.1, foxglove.websocket.v1"),
            LEGACY_REQ.replace(LEGACY, "foxglove.sdk.v1"),
            LEGACY_REQ.replace(LEGACY, "something.else"),
        ] {
            assert_eq!(offer_sdk(&modern), (modern.clone(), false));
        }
    }
}
