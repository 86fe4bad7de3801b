//! The ground station's HTTP side: a JSON status endpoint and a live page, on a small HTTP/1.1
//! server of its own (GET only, one request per connection, bounded request size and read
//! time, so a bad client cannot hold it or grow it).
//!
//! - `GET /status`: the station's view as JSON (vehicles with their latest status and link
//!   state, the merged map's size).
//! - `GET /map`: the mission's map (walls, obstacles, rooms and their cells), when the station
//!   holds it (`--map`); 404 otherwise.
//! - `GET /`: a page that polls `/status` twice a second and draws the map, the merged explored
//!   cells, each vehicle with its heading and hazard rays, and lists each vehicle's state, link
//!   health and per-room progress.
//! - `POST /mission/start`, `POST /mission/abort`: queue a mission order for the station to send
//!   to every vehicle (the page's buttons). Bind the server to loopback (the default in the
//!   docs) or a network you trust: it has no authentication of its own.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use scoutflow_transport::MissionOrder;

/// The largest request the server reads, bytes.
pub const MAX_REQUEST_BYTES: usize = 8 * 1024;

/// How long a client may take to send its request.
const READ_TIMEOUT: Duration = Duration::from_secs(1);

/// The live page (`GET /`): polls `/status`, draws `/map` on a canvas, sends the start and abort
/// orders.
const PAGE: &str = include_str!("page.html");

/// Orders waiting for the station's loop; more than this and the oldest is dropped.
const MAX_PENDING_ORDERS: usize = 16;

/// A running status server; stops when dropped.
pub struct StatusServer {
    addr: SocketAddr,
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// What the server thread and the station share.
#[derive(Default)]
struct Shared {
    status: Mutex<String>,
    map: Mutex<Option<String>>,
    orders: Mutex<std::collections::VecDeque<MissionOrder>>,
    dropped_orders: std::sync::atomic::AtomicU64,
}

impl StatusServer {
    /// Listens on `addr` (for example `127.0.0.1:8080`; port 0 picks a free one).
    pub fn start(addr: &str) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let shared = Arc::new(Shared {
            status: Mutex::new("{}".to_string()),
            ..Shared::default()
        });
        let stop = Arc::new(AtomicBool::new(false));
        let (b, s) = (Arc::clone(&shared), Arc::clone(&stop));
        let thread = std::thread::spawn(move || serve(&listener, &b, &s));
        Ok(Self {
            addr,
            shared,
            stop,
            thread: Some(thread),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Replaces the JSON answered on `/status`.
    pub fn set(&self, json: String) {
        if let Ok(mut b) = self.shared.status.lock() {
            *b = json;
        }
    }

    /// Sets the JSON answered on `/map` (the mission's map, sent once to the page).
    pub fn set_map(&self, json: String) {
        if let Ok(mut m) = self.shared.map.lock() {
            *m = Some(json);
        }
    }

    /// The mission orders posted since the last call, oldest first.
    pub fn take_orders(&self) -> Vec<MissionOrder> {
        self.shared
            .orders
            .lock()
            .map(|mut q| q.drain(..).collect())
            .unwrap_or_default()
    }

    /// Orders dropped because [`MAX_PENDING_ORDERS`] were already waiting.
    pub fn dropped_orders(&self) -> u64 {
        self.shared.dropped_orders.load(Ordering::Relaxed)
    }
}

impl Drop for StatusServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve(listener: &TcpListener, body: &Shared, stop: &AtomicBool) {
    while !stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => {
                if let Err(e) = answer(stream, body) {
                    tracing::debug!(error = %e, "status request failed");
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) => {
                tracing::warn!(error = %e, "status server: accept failed");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

/// Reads one request (up to the blank line, at most [`MAX_REQUEST_BYTES`]) and answers it.
fn answer(mut stream: TcpStream, shared: &Shared) -> std::io::Result<()> {
    stream.set_nonblocking(false)?;
    stream.set_read_timeout(Some(READ_TIMEOUT))?;
    let mut buf = Vec::new();
    let mut chunk = [0u8; 1024];
    while !buf.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = stream.read(&mut chunk)?;
        if n == 0 {
            break;
        }
        buf.extend_from_slice(&chunk[..n]);
        if buf.len() > MAX_REQUEST_BYTES {
            return respond(
                &mut stream,
                "413 Payload Too Large",
                "text/plain",
                "too large\n",
            );
        }
    }
    let text = String::from_utf8_lossy(&buf);
    let mut words = text.lines().next().unwrap_or("").split_whitespace();
    let (method, path) = (words.next().unwrap_or(""), words.next().unwrap_or(""));
    match (method, path) {
        ("GET", "/status") => {
            let json = shared.status.lock().map(|b| b.clone()).unwrap_or_default();
            respond(&mut stream, "200 OK", "application/json", &json)
        }
        ("GET", "/map") => match shared.map.lock().ok().and_then(|m| m.clone()) {
            Some(json) => respond(&mut stream, "200 OK", "application/json", &json),
            None => respond(
                &mut stream,
                "404 Not Found",
                "text/plain",
                "no map: start the ground station with --map\n",
            ),
        },
        ("GET", "/" | "/index.html") => {
            respond(&mut stream, "200 OK", "text/html; charset=utf-8", PAGE)
        }
        ("POST", "/mission/start" | "/mission/abort") => {
            let order = if path.ends_with("start") {
                MissionOrder::Start
            } else {
                MissionOrder::Abort
            };
            if let Ok(mut q) = shared.orders.lock() {
                if q.len() >= MAX_PENDING_ORDERS {
                    q.pop_front();
                    shared.dropped_orders.fetch_add(1, Ordering::Relaxed);
                }
                q.push_back(order);
            }
            let json = format!("{{\"ordered\":\"{order:?}\"}}");
            respond(&mut stream, "202 Accepted", "application/json", &json)
        }
        (_, "/status" | "/map" | "/" | "/index.html" | "/mission/start" | "/mission/abort") => {
            respond(
                &mut stream,
                "405 Method Not Allowed",
                "text/plain",
                "GET /, /status, /map; POST /mission/start, /mission/abort\n",
            )
        }
        _ => respond(&mut stream, "404 Not Found", "text/plain", "not found\n"),
    }
}

fn respond(stream: &mut TcpStream, status: &str, kind: &str, body: &str) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(body.as_bytes())?;
    stream.flush()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn get(addr: SocketAddr, request: &[u8]) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(request).unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        out
    }

    #[test]
    fn serves_status_and_page_and_refuses_the_rest() {
        let server = StatusServer::start("127.0.0.1:0").unwrap();
        server.set(r#"{"mission":"m","vehicles":[]}"#.to_string());
        let a = server.addr();
        let status = get(a, b"GET /status HTTP/1.1\r\nHost: x\r\n\r\n");
        assert!(status.starts_with("HTTP/1.1 200 OK"), "{status}");
        assert!(
            status.ends_with(r#"{"mission":"m","vehicles":[]}"#),
            "{status}"
        );
        let page = get(a, b"GET / HTTP/1.1\r\n\r\n");
        assert!(page.contains("fetch('/status')"), "{page}");
        assert!(get(a, b"GET /nope HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 404"));
        assert!(get(a, b"POST /status HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 405"));
        assert!(get(a, b"GET /mission/start HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 405"));
        // No map until the station sets one.
        assert!(get(a, b"GET /map HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 404"));
        server.set_map(r#"{"rooms":[]}"#.to_string());
        assert!(get(a, b"GET /map HTTP/1.1\r\n\r\n").ends_with(r#"{"rooms":[]}"#));
        // Orders queue in order; past the bound the oldest go and are counted.
        assert!(server.take_orders().is_empty());
        let start = get(
            a,
            b"POST /mission/start HTTP/1.1\r\nContent-Length: 0\r\n\r\n",
        );
        assert!(start.starts_with("HTTP/1.1 202"), "{start}");
        assert!(get(a, b"POST /mission/abort HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 202"));
        assert_eq!(
            server.take_orders(),
            vec![MissionOrder::Start, MissionOrder::Abort]
        );
        for _ in 0..MAX_PENDING_ORDERS + 3 {
            get(a, b"POST /mission/abort HTTP/1.1\r\n\r\n");
        }
        assert_eq!(server.take_orders().len(), MAX_PENDING_ORDERS);
        assert_eq!(server.dropped_orders(), 3);
        let big = vec![b'a'; MAX_REQUEST_BYTES + 10];
        assert!(get(a, &big).starts_with("HTTP/1.1 413"));
        // A client that sends nothing is dropped after the read timeout; others still get in.
        let _idle = TcpStream::connect(a).unwrap();
        assert!(get(a, b"GET /status HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 200"));
    }
}
