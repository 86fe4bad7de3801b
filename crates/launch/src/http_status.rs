//! The ground station's HTTP side: a JSON status endpoint, a stream of it, and a live page, on
//! axum (hyper's HTTP/1.1 underneath), served from a tokio runtime on a thread of its own so
//! the rest of the station stays synchronous.
//!
//! - `GET /status`: the station's view as JSON (vehicles with their latest status and link
//!   state, the merged map's size), for scripts.
//! - `GET /events`: the same JSON pushed as server-sent events (`event: status`) whenever it
//!   changes, at most every [`EVENT_GAP`]; the page follows this instead of polling.
//! - `GET /map`: the mission's map (walls, obstacles, rooms and their cells), when the station
//!   holds it (`--map`); 404 otherwise.
//! - `GET /`: the page: draws the map, the merged explored cells, each vehicle with its heading
//!   and hazard rays, lists each vehicle's state, link health and per-room progress, and has
//!   the Start and Abort buttons.
//! - `POST /mission/start`, `POST /mission/abort`: queue a mission order for the station to send
//!   to every vehicle. These change the mission and need `Authorization: Bearer TOKEN`; anything
//!   else is answered 401 and queues nothing.
//!
//! The token is 128 random bits from the operating system made at start-up (or one the
//! operator gives, [`check_token`]), compared in constant time. The read-only views are open
//! when the server listens on a loopback address; on any other address they need the token
//! too (the header, or `?token=` in the query, which is how the page's event stream sends it).
//! The page itself (`/`) holds no data and is always served.
//!
//! Bounds, so a bad client can neither hold the server nor grow it: a request's headers must
//! arrive within [`READ_TIMEOUT`] and fit in [`MAX_HEADER_BYTES`] (431 otherwise), a body is at
//! most [`MAX_BODY_BYTES`] (413), at most [`MAX_CONNECTIONS`] connections are served at once
//! (the rest are closed at once), one request a connection.

use std::collections::VecDeque;
use std::net::{SocketAddr, TcpListener};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{ConnectInfo, DefaultBodyLimit, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use scoutflow_transport::MissionOrder;
use tokio::sync::watch;

/// The largest request head (request line and headers) the server reads, bytes.
pub const MAX_HEADER_BYTES: usize = 8 * 1024;

/// The largest request body the server takes, bytes (the orders carry none).
pub const MAX_BODY_BYTES: usize = 1024;

/// How long a client may take to send its request's head.
pub const READ_TIMEOUT: Duration = Duration::from_secs(2);

/// Connections served at once (event streams included); past it a new one is closed.
pub const MAX_CONNECTIONS: usize = 64;

/// The least time between two status events on one stream.
pub const EVENT_GAP: Duration = Duration::from_millis(100);

/// The live page (`GET /`): follows `/events`, draws `/map` on a canvas, sends the start and
/// abort orders with the token.
const PAGE: &str = include_str!("page.html");

/// Orders waiting for the station's loop; more than this and the oldest is dropped.
const MAX_PENDING_ORDERS: usize = 16;

/// What a refused request is told.
const UNAUTHORIZED: &str = "{\"error\":\"unauthorized: this needs the header 'Authorization: Bearer TOKEN' with the token the ground station printed at start-up (its live page URL carries it as #token=...)\"}";

/// Token lengths an operator may give, characters.
const TOKEN_LEN: std::ops::RangeInclusive<usize> = 16..=128;

/// Why a token given by the operator is refused, or `Ok`: 16 to 128 characters of
/// `A-Z a-z 0-9 . _ ~ -` (the characters a URL carries as they are).
pub fn check_token(token: &str) -> Result<(), String> {
    if !TOKEN_LEN.contains(&token.len()) {
        return Err(format!(
            "the HTTP token has {} characters; it needs {} to {}",
            token.len(),
            TOKEN_LEN.start(),
            TOKEN_LEN.end()
        ));
    }
    if let Some(c) = token
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '~' | '-')))
    {
        return Err(format!(
            "the HTTP token holds {c:?}; only A-Z a-z 0-9 . _ ~ - are allowed"
        ));
    }
    Ok(())
}

/// A fresh token: 128 bits from the operating system, as 32 hex digits.
fn new_token() -> std::io::Result<String> {
    let mut bits = [0u8; 16];
    getrandom::fill(&mut bits)
        .map_err(|e| std::io::Error::other(format!("no random bits for the HTTP token: {e}")))?;
    Ok(bits.iter().map(|b| format!("{b:02x}")).collect())
}

/// `a == b` in time that depends only on their lengths.
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let diff = a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

/// A running status server; stops when dropped.
pub struct StatusServer {
    addr: SocketAddr,
    shared: Arc<Shared>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

/// What the server's tasks and the station share.
struct Shared {
    token: String,
    /// Whether the read-only views need the token too (a non-loopback address).
    views_need_token: bool,
    status: watch::Sender<Arc<str>>,
    map: Mutex<Option<Arc<str>>>,
    orders: Mutex<VecDeque<MissionOrder>>,
    dropped_orders: AtomicU64,
    refused: AtomicU64,
}

impl Shared {
    /// Whether `headers` (or `query`'s `token=`, where it is allowed) carry the token.
    fn authorised(&self, headers: &HeaderMap, query: Option<&str>) -> bool {
        let from_header = headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| {
                // The scheme's name is case-insensitive (RFC 9110).
                let (scheme, token) = v.split_once(' ')?;
                scheme.eq_ignore_ascii_case("bearer").then_some(token)
            })
            .map(str::trim);
        let from_query = || {
            query?
                .split('&')
                .find_map(|kv| kv.strip_prefix("token="))
                .map(str::trim)
        };
        from_header
            .or_else(from_query)
            .is_some_and(|t| same_secret(t.as_bytes(), self.token.as_bytes()))
    }
}

impl StatusServer {
    /// Listens on `addr` (for example `127.0.0.1:8080`; port 0 picks a free one), with a fresh
    /// random token ([`StatusServer::token`]).
    pub fn start(addr: &str) -> std::io::Result<Self> {
        Self::start_with_token(addr, None)
    }

    /// Listens on `addr` with `token` (checked by [`check_token`]), or a fresh random one.
    pub fn start_with_token(addr: &str, token: Option<&str>) -> std::io::Result<Self> {
        let token = match token {
            Some(t) => {
                check_token(t)
                    .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?;
                t.to_string()
            }
            None => new_token()?,
        };
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let shared = Arc::new(Shared {
            token,
            views_need_token: !addr.ip().is_loopback(),
            status: watch::Sender::new(Arc::from("{}")),
            map: Mutex::new(None),
            orders: Mutex::new(VecDeque::new()),
            dropped_orders: AtomicU64::new(0),
            refused: AtomicU64::new(0),
        });
        let router = router(Arc::clone(&shared));
        let (stop, stopped) = tokio::sync::oneshot::channel();
        let thread = std::thread::Builder::new()
            .name("ground-http".to_string())
            .spawn(move || {
                runtime.block_on(async move {
                    match tokio::net::TcpListener::from_std(listener) {
                        Ok(l) => serve(l, router, stopped).await,
                        Err(e) => tracing::error!(error = %e, "status server: cannot listen"),
                    }
                });
                // Dropping the runtime ends every connection still open (event streams too).
                drop(runtime);
            })?;
        Ok(Self {
            addr,
            shared,
            stop: Some(stop),
            thread: Some(thread),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The token that mission orders must carry (`Authorization: Bearer TOKEN`).
    pub fn token(&self) -> &str {
        &self.shared.token
    }

    /// Whether the read-only views need the token too (it listens on a non-loopback address).
    pub fn views_need_token(&self) -> bool {
        self.shared.views_need_token
    }

    /// Replaces the JSON answered on `/status`; the event streams send it if it changed.
    pub fn set(&self, json: String) {
        self.shared.status.send_if_modified(|cur| {
            if **cur == *json {
                false
            } else {
                *cur = Arc::from(json);
                true
            }
        });
    }

    /// Sets the JSON answered on `/map` (the mission's map, sent once to the page).
    pub fn set_map(&self, json: String) {
        if let Ok(mut m) = self.shared.map.lock() {
            *m = Some(Arc::from(json));
        }
    }

    /// The mission orders posted (with the token) since the last call, oldest first.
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

    /// Requests refused for want of the token (401), since start.
    pub fn refused_requests(&self) -> u64 {
        self.shared.refused.load(Ordering::Relaxed)
    }
}

impl Drop for StatusServer {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The routes: open views, views behind the token on a non-loopback address, orders behind
/// the token always.
fn router(shared: Arc<Shared>) -> Router {
    let views = Router::new()
        .route("/status", get(status))
        .route("/events", get(events))
        .route("/map", get(map))
        .route_layer(middleware::from_fn_with_state(
            Arc::clone(&shared),
            views_guard,
        ));
    let orders = Router::new()
        .route("/mission/start", post(order_start))
        .route("/mission/abort", post(order_abort))
        .route_layer(middleware::from_fn_with_state(
            Arc::clone(&shared),
            orders_guard,
        ));
    Router::new()
        .route("/", get(page))
        .route("/index.html", get(page))
        .merge(views)
        .merge(orders)
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .with_state(shared)
}

/// Accepts connections until `stopped`, each served on its own task.
async fn serve(
    listener: tokio::net::TcpListener,
    router: Router,
    mut stopped: tokio::sync::oneshot::Receiver<()>,
) {
    let slots = Arc::new(tokio::sync::Semaphore::new(MAX_CONNECTIONS));
    loop {
        let (stream, peer) = tokio::select! {
            _ = &mut stopped => return,
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    tracing::warn!(error = %e, "status server: accept failed");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
        };
        let Ok(slot) = Arc::clone(&slots).try_acquire_owned() else {
            tracing::warn!(%peer, "status server: {MAX_CONNECTIONS} connections open, one more closed");
            drop(stream);
            continue;
        };
        let router = router.clone();
        tokio::spawn(async move {
            let service = hyper::service::service_fn(move |mut req: hyper::Request<_>| {
                req.extensions_mut().insert(ConnectInfo(peer));
                tower::ServiceExt::oneshot(router.clone(), req.map(Body::new))
            });
            let served = hyper::server::conn::http1::Builder::new()
                .timer(hyper_util::rt::TokioTimer::new())
                .header_read_timeout(READ_TIMEOUT)
                .max_header_size(MAX_HEADER_BYTES)
                .keep_alive(false)
                .serve_connection(hyper_util::rt::TokioIo::new(stream), service)
                .await;
            if let Err(e) = served {
                tracing::debug!(%peer, error = %e, "status request failed");
            }
            drop(slot);
        });
    }
}

/// Refuses, with 401, a request without the token.
fn refuse(shared: &Shared, req: &Request) -> Response {
    shared.refused.fetch_add(1, Ordering::Relaxed);
    let peer = req
        .extensions()
        .get::<ConnectInfo<SocketAddr>>()
        .map(|c| c.0.to_string())
        .unwrap_or_default();
    tracing::warn!(%peer, method = %req.method(), path = %req.uri().path(), "status server: refused a request without the token");
    let mut r = (
        StatusCode::UNAUTHORIZED,
        [(header::CONTENT_TYPE, "application/json")],
        UNAUTHORIZED,
    )
        .into_response();
    r.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        HeaderValue::from_static("Bearer realm=\"scoutflow ground station\""),
    );
    r
}

/// Orders need the token in the `Authorization` header.
async fn orders_guard(State(shared): State<Arc<Shared>>, req: Request, next: Next) -> Response {
    if shared.authorised(req.headers(), None) {
        next.run(req).await
    } else {
        refuse(&shared, &req)
    }
}

/// Views need it only off loopback, in the header or the query (an event stream's only way).
async fn views_guard(State(shared): State<Arc<Shared>>, req: Request, next: Next) -> Response {
    if !shared.views_need_token || shared.authorised(req.headers(), req.uri().query()) {
        next.run(req).await
    } else {
        refuse(&shared, &req)
    }
}

fn json(body: Arc<str>) -> Response {
    (
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body.to_string(),
    )
        .into_response()
}

async fn page() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        PAGE,
    )
        .into_response()
}

async fn status(State(shared): State<Arc<Shared>>) -> Response {
    let now = shared.status.borrow().clone();
    json(now)
}

async fn map(State(shared): State<Arc<Shared>>) -> Response {
    match shared.map.lock().ok().and_then(|m| m.clone()) {
        Some(m) => json(m),
        None => (
            StatusCode::NOT_FOUND,
            "no map: start the ground station with --map\n",
        )
            .into_response(),
    }
}

/// The status now, then each change (the latest one, at most every [`EVENT_GAP`]), until the
/// station stops.
async fn events(State(shared): State<Arc<Shared>>) -> Response {
    let rx = shared.status.subscribe();
    let stream = futures_util::stream::unfold((rx, true), |(mut rx, first)| async move {
        if !first {
            tokio::time::sleep(EVENT_GAP).await;
            rx.changed().await.ok()?;
        }
        let now = Arc::clone(&rx.borrow_and_update());
        let event = Event::default().event("status").data(&*now);
        Some((Ok::<_, std::convert::Infallible>(event), (rx, false)))
    });
    let mut r = Sse::new(stream)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(10)))
        .into_response();
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}

/// Queues `order` (the oldest goes past [`MAX_PENDING_ORDERS`]).
fn queue(shared: &Shared, order: MissionOrder) -> Response {
    if let Ok(mut q) = shared.orders.lock() {
        if q.len() >= MAX_PENDING_ORDERS {
            q.pop_front();
            shared.dropped_orders.fetch_add(1, Ordering::Relaxed);
        }
        q.push_back(order);
    }
    (
        StatusCode::ACCEPTED,
        [(header::CONTENT_TYPE, "application/json")],
        format!("{{\"ordered\":\"{order:?}\"}}"),
    )
        .into_response()
}

// The body is taken (and so bounded by DefaultBodyLimit: 413 past it) and ignored.
async fn order_start(State(shared): State<Arc<Shared>>, _body: Bytes) -> Response {
    queue(&shared, MissionOrder::Start)
}

async fn order_abort(State(shared): State<Arc<Shared>>, _body: Bytes) -> Response {
    queue(&shared, MissionOrder::Abort)
}

async fn not_found() -> Response {
    (
        StatusCode::NOT_FOUND,
        "not found: GET /, /status, /events, /map; POST /mission/start, /mission/abort\n",
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use std::io::{BufRead, BufReader, Read, Write};
    use std::net::TcpStream;

    fn ask(addr: SocketAddr, request: &[u8]) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        s.write_all(request).unwrap();
        let mut out = Vec::new();
        let _ = s.read_to_end(&mut out);
        String::from_utf8_lossy(&out).into_owned()
    }

    fn post(addr: SocketAddr, path: &str, auth: Option<&str>) -> String {
        let auth = auth
            .map(|a| format!("Authorization: {a}\r\n"))
            .unwrap_or_default();
        ask(
            addr,
            format!("POST {path} HTTP/1.1\r\nHost: x\r\n{auth}Content-Length: 0\r\n\r\n")
                .as_bytes(),
        )
    }

    #[test]
    fn tokens_are_random_and_checked() {
        let (a, b) = (new_token().unwrap(), new_token().unwrap());
        assert_eq!(a.len(), 32);
        assert_ne!(a, b);
        assert!(check_token(&a).is_ok());
        assert!(check_token("short").unwrap_err().contains("5 characters"));
        assert!(
            check_token("a token with spaces")
                .unwrap_err()
                .contains("' '")
        );
        assert!(check_token(&"x".repeat(129)).is_err());
        assert!(same_secret(b"abc", b"abc"));
        assert!(!same_secret(b"abc", b"abd"));
        assert!(!same_secret(b"abc", b"abcd"));
        assert!(StatusServer::start_with_token("127.0.0.1:0", Some("bad")).is_err());
    }

    #[test]
    fn serves_status_and_page_and_refuses_the_rest() {
        let server = StatusServer::start("127.0.0.1:0").unwrap();
        assert!(!server.views_need_token());
        let token = server.token().to_string();
        let bearer = format!("Bearer {token}");
        server.set(r#"{"mission":"m","vehicles":[]}"#.to_string());
        let a = server.addr();
        let status = ask(a, b"GET /status HTTP/1.1\r\nHost: x\r\n\r\n");
        assert!(status.starts_with("HTTP/1.1 200 OK"), "{status}");
        assert!(
            status.ends_with(r#"{"mission":"m","vehicles":[]}"#),
            "{status}"
        );
        let page = ask(a, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n");
        assert!(page.contains("new EventSource("), "{page}");
        assert!(ask(a, b"GET /nope HTTP/1.1\r\nHost: x\r\n\r\n").starts_with("HTTP/1.1 404"));
        assert!(ask(a, b"POST /status HTTP/1.1\r\nHost: x\r\n\r\n").starts_with("HTTP/1.1 405"));
        // The orders' routes ask for the token before anything else.
        assert!(
            ask(a, b"GET /mission/start HTTP/1.1\r\nHost: x\r\n\r\n").starts_with("HTTP/1.1 401")
        );
        let get_order =
            format!("GET /mission/start HTTP/1.1\r\nHost: x\r\nAuthorization: {bearer}\r\n\r\n");
        assert!(ask(a, get_order.as_bytes()).starts_with("HTTP/1.1 405"));
        // No map until the station sets one.
        assert!(ask(a, b"GET /map HTTP/1.1\r\nHost: x\r\n\r\n").starts_with("HTTP/1.1 404"));
        server.set_map(r#"{"rooms":[]}"#.to_string());
        assert!(ask(a, b"GET /map HTTP/1.1\r\nHost: x\r\n\r\n").ends_with(r#"{"rooms":[]}"#));

        // Orders without the token, with a wrong one, or in another scheme: 401, nothing queued.
        let wrong = format!("Bearer {}", "0".repeat(32));
        let basic = format!("Basic {token}");
        for auth in [
            None,
            Some(wrong.as_str()),
            Some(basic.as_str()),
            Some("Bearer "),
        ] {
            for path in ["/mission/start", "/mission/abort"] {
                let r = post(a, path, auth);
                assert!(r.starts_with("HTTP/1.1 401"), "{auth:?} {path}: {r}");
                assert!(r.contains("www-authenticate: Bearer"), "{r}");
                assert!(r.ends_with(UNAUTHORIZED), "{r}");
            }
        }
        // Nor does the query open an order.
        let q = format!("POST /mission/start?token={token} HTTP/1.1\r\nHost: x\r\n\r\n");
        assert!(ask(a, q.as_bytes()).starts_with("HTTP/1.1 401"));
        assert!(server.take_orders().is_empty());
        assert_eq!(server.refused_requests(), 10);

        // With it, orders queue in order; past the bound the oldest go and are counted.
        let start = post(a, "/mission/start", Some(&bearer));
        assert!(start.starts_with("HTTP/1.1 202"), "{start}");
        assert!(start.ends_with(r#"{"ordered":"Start"}"#), "{start}");
        assert!(post(a, "/mission/abort", Some(&bearer)).starts_with("HTTP/1.1 202"));
        assert_eq!(
            server.take_orders(),
            vec![MissionOrder::Start, MissionOrder::Abort]
        );
        for _ in 0..MAX_PENDING_ORDERS + 3 {
            post(a, "/mission/abort", Some(&bearer));
        }
        assert_eq!(server.take_orders().len(), MAX_PENDING_ORDERS);
        assert_eq!(server.dropped_orders(), 3);

        // Bounds: a body past the limit, a head past the limit, garbage.
        let big = format!(
            "POST /mission/start HTTP/1.1\r\nHost: x\r\nAuthorization: {bearer}\r\nContent-Length: {}\r\n\r\n{}",
            MAX_BODY_BYTES + 1,
            "a".repeat(MAX_BODY_BYTES + 1)
        );
        assert!(ask(a, big.as_bytes()).starts_with("HTTP/1.1 413"));
        assert!(server.take_orders().is_empty());
        let head = format!(
            "GET /status HTTP/1.1\r\nHost: x\r\nX-Big: {}\r\n\r\n",
            "a".repeat(MAX_HEADER_BYTES)
        );
        assert!(ask(a, head.as_bytes()).starts_with("HTTP/1.1 431"));
        let junk = ask(a, &[0xff; 300]);
        assert!(
            junk.is_empty() || junk.starts_with("HTTP/1.1 400"),
            "{junk}"
        );
        // A client that sends nothing is dropped after the read timeout; others still get in.
        let idle = TcpStream::connect(a).unwrap();
        assert!(ask(a, b"GET /status HTTP/1.1\r\nHost: x\r\n\r\n").starts_with("HTTP/1.1 200"));
        let mut idle = idle;
        idle.set_read_timeout(Some(READ_TIMEOUT * 3)).unwrap();
        let mut rest = Vec::new();
        let _ = idle.read_to_end(&mut rest);
        assert!(
            rest.is_empty() || String::from_utf8_lossy(&rest).starts_with("HTTP/1.1 408"),
            "{rest:?}"
        );
    }

    #[test]
    fn events_push_each_change_and_stop_with_the_server() {
        let server = StatusServer::start("127.0.0.1:0").unwrap();
        server.set(r#"{"n":1}"#.to_string());
        let s = TcpStream::connect(server.addr()).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        (&s).write_all(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
            .unwrap();
        let mut lines = BufReader::new(s).lines();
        let mut head = Vec::new();
        for line in lines.by_ref() {
            let line = line.unwrap();
            if line.is_empty() {
                break;
            }
            head.push(line.to_ascii_lowercase());
        }
        assert!(head[0].starts_with("http/1.1 200"), "{head:?}");
        assert!(
            head.iter().any(|h| h == "content-type: text/event-stream"),
            "{head:?}"
        );
        // Chunked: the data lines are what matter here.
        let mut data = lines
            .by_ref()
            .map(Result::unwrap)
            .filter_map(|l| l.strip_prefix("data: ").map(str::to_string));
        assert_eq!(data.next().unwrap(), r#"{"n":1}"#);
        server.set(r#"{"n":1}"#.to_string()); // unchanged: no event
        server.set(r#"{"n":2}"#.to_string());
        assert_eq!(data.next().unwrap(), r#"{"n":2}"#);
        server.set(r#"{"n":3}"#.to_string());
        assert_eq!(data.next().unwrap(), r#"{"n":3}"#);
        // Dropping the server ends the stream (and does not hang on it).
        let t = std::time::Instant::now();
        drop(server);
        assert!(data.next().is_none());
        assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
    }

    #[test]
    fn off_loopback_the_views_need_the_token_too() {
        // Listening on every address, reached here over loopback only.
        let server =
            StatusServer::start_with_token("0.0.0.0:0", Some("a-script-token-1234")).unwrap();
        assert!(server.views_need_token());
        let a = SocketAddr::from(([127, 0, 0, 1], server.addr().port()));
        server.set(r#"{"ok":true}"#.to_string());
        // The page (no data) is served; the data needs the token.
        assert!(ask(a, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n").starts_with("HTTP/1.1 200"));
        for path in [
            "/status",
            "/map",
            "/events",
            "/status?token=wrong-token-00000",
        ] {
            let r = ask(
                a,
                format!("GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").as_bytes(),
            );
            assert!(r.starts_with("HTTP/1.1 401"), "{path}: {r}");
        }
        let r = ask(
            a,
            b"GET /status HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer a-script-token-1234\r\n\r\n",
        );
        assert!(r.ends_with(r#"{"ok":true}"#), "{r}");
        let r = ask(
            a,
            b"GET /status HTTP/1.1\r\nHost: x\r\nAuthorization: bearer a-script-token-1234\r\n\r\n",
        );
        assert!(r.ends_with(r#"{"ok":true}"#), "{r}");
        let r = ask(
            a,
            b"GET /status?x=1&token=a-script-token-1234 HTTP/1.1\r\nHost: x\r\n\r\n",
        );
        assert!(r.ends_with(r#"{"ok":true}"#), "{r}");
    }
}
