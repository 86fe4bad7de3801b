//! The ground station's HTTP side: a JSON status endpoint and a live page, on a small HTTP/1.1
//! server of its own (GET only, one request per connection, bounded request size and read
//! time, so a bad client cannot hold it or grow it).
//!
//! - `GET /status`: the station's view as JSON (vehicles with their latest status and link
//!   state, the merged map's size).
//! - `GET /`: a page that polls `/status` twice a second and shows each vehicle's state,
//!   position, heading and the per-room progress.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The largest request the server reads, bytes.
pub const MAX_REQUEST_BYTES: usize = 8 * 1024;

/// How long a client may take to send its request.
const READ_TIMEOUT: Duration = Duration::from_secs(1);

const PAGE: &str = r#"<!doctype html>
<html><head><meta charset="utf-8"><title>Scoutflow ground station</title>
<style>body{font-family:sans-serif;margin:1em}table{border-collapse:collapse}
td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}.down{color:#b00}</style></head>
<body><h1>Scoutflow ground station</h1><p id="mission"></p>
<table id="vehicles"><thead><tr><th>vehicle</th><th>link</th><th>mode</th><th>t (s)</th>
<th>x (m)</th><th>y (m)</th><th>heading (deg)</th><th>rooms searched</th></tr></thead>
<tbody></tbody></table><p id="map"></p>
<script>
async function tick(){
  try{
    const s = await (await fetch('/status')).json();
    document.getElementById('mission').textContent = 'mission ' + s.mission;
    const rows = s.vehicles.map(v => {
      const st = v.status;
      const done = st ? st.rooms.filter(r => r.searched).length + ' of ' + st.rooms.length : '-';
      return '<tr><td>uav' + v.id + '</td><td class="' + (v.alive ? '' : 'down') + '">' +
        (v.alive ? 'up' : 'down') + '</td><td>' + (st ? st.mode : '-') + '</td><td>' +
        (st ? st.time_s.toFixed(1) : '-') + '</td><td>' + (st ? st.pose.x_m.toFixed(2) : '-') +
        '</td><td>' + (st ? st.pose.y_m.toFixed(2) : '-') + '</td><td>' +
        (st ? (st.pose.yaw_rad * 180 / Math.PI).toFixed(0) : '-') + '</td><td>' + done + '</td></tr>';
    });
    document.querySelector('#vehicles tbody').innerHTML = rows.join('');
    document.getElementById('map').textContent = s.merged_cells === null ? '' :
      'merged map: ' + s.merged_cells + ' cells';
  }catch(e){ document.getElementById('mission').textContent = 'no status: ' + e; }
}
setInterval(tick, 500); tick();
</script></body></html>
"#;

/// A running status server; stops when dropped.
pub struct StatusServer {
    addr: SocketAddr,
    body: Arc<Mutex<String>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl StatusServer {
    /// Listens on `addr` (for example `127.0.0.1:8080`; port 0 picks a free one).
    pub fn start(addr: &str) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let body = Arc::new(Mutex::new("{}".to_string()));
        let stop = Arc::new(AtomicBool::new(false));
        let (b, s) = (Arc::clone(&body), Arc::clone(&stop));
        let thread = std::thread::spawn(move || serve(&listener, &b, &s));
        Ok(Self {
            addr,
            body,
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
        if let Ok(mut b) = self.body.lock() {
            *b = json;
        }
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

fn serve(listener: &TcpListener, body: &Mutex<String>, stop: &AtomicBool) {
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
fn answer(mut stream: TcpStream, body: &Mutex<String>) -> std::io::Result<()> {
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
    if method != "GET" {
        return respond(
            &mut stream,
            "405 Method Not Allowed",
            "text/plain",
            "GET only\n",
        );
    }
    match path {
        "/status" => {
            let json = body.lock().map(|b| b.clone()).unwrap_or_default();
            respond(&mut stream, "200 OK", "application/json", &json)
        }
        "/" | "/index.html" => respond(&mut stream, "200 OK", "text/html; charset=utf-8", PAGE),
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
        let big = vec![b'a'; MAX_REQUEST_BYTES + 10];
        assert!(get(a, &big).starts_with("HTTP/1.1 413"));
        // A client that sends nothing is dropped after the read timeout; others still get in.
        let _idle = TcpStream::connect(a).unwrap();
        assert!(get(a, b"GET /status HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 200"));
    }
}
