//! The console's HTTP server: the page, its state as JSON, the state pushed as server-sent
//! events, and the worker's buttons as POSTs. One thread accepts; each request gets its own
//! thread, because an event stream stays open for the whole episode.
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page |
//! | `GET /state` | the latest [`Snapshot`](super::Snapshot) |
//! | `GET /events` | every snapshot as it is published (`text/event-stream`) |
//! | `POST /api/answer` | `{"task": "t01", "accept": false}` |
//! | `POST /api/done` | `{"task": "t02"}` |

use std::io::{Read as _, Write as _};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::Duration;

use tiny_http::{Header, Method, Request, Response, Server};

use tandem_agents::human::buttons::{
    BodyError, ChannelButtons, MAX_PRESS_BODY, PressKind, Pressed, Refusal, parse_press,
};
use tandem_core::task::TaskSet;

/// The largest request body taken (a press is a few dozen bytes).
const MAX_BODY: usize = MAX_PRESS_BODY;
/// How long a press waits for the episode's verdict.
const VERDICT_WAIT: Duration = Duration::from_secs(2);
/// An event stream with nothing new sends a comment this often, so proxies keep it open and
/// a closed tab is noticed.
const KEEPALIVE: Duration = Duration::from_secs(10);

const PAGE: &str = include_str!("page.html");

#[derive(Clone, Debug)]
pub struct ConsoleConfig {
    pub addr: SocketAddr,
    /// Required on every request when set: `Authorization: Bearer TOKEN` or `?token=TOKEN`.
    /// Listening beyond loopback without one is refused.
    pub token: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum ConsoleError {
    #[error(
        "the console would listen on {0}, beyond loopback, without a token: give --console-token (or TANDEM_CONSOLE_TOKEN), or bind 127.0.0.1"
    )]
    NeedsToken(SocketAddr),
    #[error("the console token must be 8 to 128 URL-safe characters (letters, digits, - _ . ~)")]
    BadToken,
    #[error("cannot listen on {addr}: {reason}")]
    Bind { addr: SocketAddr, reason: String },
}

/// The latest published state.
struct Latest {
    seq: u64,
    json: Arc<String>,
}

struct Shared {
    latest: Mutex<Latest>,
    changed: Condvar,
    closing: AtomicBool,
    /// Where presses go; `None` when the worker is simulated (the page only watches).
    presses: Mutex<Option<mpsc::Sender<Pressed>>>,
    task_ids: Vec<String>,
    token: Option<String>,
}

/// A running console. Dropping it (or [`Console::close`]) stops the server and ends every
/// event stream.
pub struct Console {
    shared: Arc<Shared>,
    server: Arc<Server>,
    accept: Option<JoinHandle<()>>,
    addr: SocketAddr,
}

fn token_ok(token: &str) -> bool {
    (8..=128).contains(&token.len())
        && token
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.~".contains(&b))
}

impl Console {
    /// Starts serving `set`'s episode. With `buttons`, the returned [`ChannelButtons`] carry
    /// the worker's presses to the episode; without, the page only watches.
    pub fn start(
        config: &ConsoleConfig,
        set: &TaskSet,
        buttons: bool,
    ) -> Result<(Console, Option<ChannelButtons>), ConsoleError> {
        if let Some(t) = &config.token
            && !token_ok(t)
        {
            return Err(ConsoleError::BadToken);
        }
        if !config.addr.ip().is_loopback() && config.token.is_none() {
            return Err(ConsoleError::NeedsToken(config.addr));
        }
        let server = Server::http(config.addr).map_err(|e| ConsoleError::Bind {
            addr: config.addr,
            reason: e.to_string(),
        })?;
        let addr = server.server_addr().to_ip().unwrap_or(config.addr);
        let (sender, receiver) = mpsc::channel();
        let shared = Arc::new(Shared {
            latest: Mutex::new(Latest {
                seq: 0,
                json: Arc::new("{}".into()),
            }),
            changed: Condvar::new(),
            closing: AtomicBool::new(false),
            presses: Mutex::new(buttons.then_some(sender)),
            task_ids: set.tasks.iter().map(|t| t.id.clone()).collect(),
            token: config.token.clone(),
        });
        let server = Arc::new(server);
        let accept = {
            let (server, shared) = (Arc::clone(&server), Arc::clone(&shared));
            std::thread::Builder::new()
                .name("console-accept".into())
                .spawn(move || {
                    for request in server.incoming_requests() {
                        if shared.closing.load(Ordering::Relaxed) {
                            break;
                        }
                        let shared = Arc::clone(&shared);
                        // A request whose thread cannot start is dropped; the browser retries.
                        let _ = std::thread::Builder::new()
                            .name("console-request".into())
                            .spawn(move || handle(request, &shared));
                    }
                })
                .map_err(|e| ConsoleError::Bind {
                    addr,
                    reason: e.to_string(),
                })?
        };
        let console = Console {
            shared,
            server,
            accept: Some(accept),
            addr,
        };
        Ok((console, buttons.then_some(ChannelButtons(receiver))))
    }

    /// Whether the page's buttons are taken (a person plays the worker).
    pub fn takes_presses(&self) -> bool {
        self.shared.presses.lock().is_ok_and(|p| p.is_some())
    }

    /// The address it listens on (the real port when 0 was asked for).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address, with the token when one is needed.
    pub fn url(&self) -> String {
        let host = if self.addr.ip().is_unspecified() {
            "127.0.0.1".to_string()
        } else {
            self.addr.ip().to_string()
        };
        let host = if self.addr.is_ipv6() && !self.addr.ip().is_unspecified() {
            format!("[{host}]")
        } else {
            host
        };
        match &self.shared.token {
            Some(t) => format!("http://{host}:{}/?token={t}", self.addr.port()),
            None => format!("http://{host}:{}/", self.addr.port()),
        }
    }

    /// A handle the episode's telemetry publishes through.
    pub(super) fn publisher(&self) -> Publisher {
        Publisher(Arc::clone(&self.shared))
    }

    /// Stops taking presses: the episode is over. The page stays up until [`Console::close`].
    pub fn end_presses(&self) {
        if let Ok(mut p) = self.shared.presses.lock() {
            *p = None;
        }
    }

    pub fn close(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.closing.store(true, Ordering::Relaxed);
        self.shared.changed.notify_all();
        self.server.unblock();
        if let Some(accept) = self.accept.take() {
            let _ = accept.join();
        }
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Publishes to a console from the episode's thread.
pub(super) struct Publisher(Arc<Shared>);

impl Publisher {
    pub(super) fn publish(&self, json: String) -> u64 {
        publish(&self.0, json)
    }

    pub(super) fn next_seq(&self) -> u64 {
        self.0.latest.lock().map_or(0, |l| l.seq + 1)
    }
}

fn publish(shared: &Shared, json: String) -> u64 {
    // A poisoned lock means a request thread panicked mid-read; the state itself is whole.
    let mut latest = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
    latest.seq += 1;
    latest.json = Arc::new(json);
    let seq = latest.seq;
    drop(latest);
    shared.changed.notify_all();
    seq
}

fn header(name: &str, value: &str) -> Header {
    // Invariant: every name and value here is a fixed ASCII string.
    Header::from_bytes(name.as_bytes(), value.as_bytes()).expect("an ASCII header")
}

fn json_response(status: u16, body: serde_json::Value) -> Response<std::io::Cursor<Vec<u8>>> {
    Response::from_string(body.to_string())
        .with_status_code(status)
        .with_header(header("Content-Type", "application/json"))
        .with_header(header("Cache-Control", "no-store"))
}

fn error(status: u16, reason: impl Into<String>) -> Response<std::io::Cursor<Vec<u8>>> {
    json_response(status, serde_json::json!({ "error": reason.into() }))
}

/// The query's `token`, if any.
fn query_token(url: &str) -> Option<&str> {
    let query = url.split_once('?')?.1;
    query.split('&').find_map(|kv| kv.strip_prefix("token="))
}

fn authorised(
    request: &Request,
    shared: &Shared,
) -> Result<(), Response<std::io::Cursor<Vec<u8>>>> {
    let Some(expected) = &shared.token else {
        return Ok(());
    };
    let bearer = request
        .headers()
        .iter()
        .find(|h| h.field.equiv("Authorization"))
        .and_then(|h| h.value.as_str().strip_prefix("Bearer "));
    let given = bearer.or_else(|| query_token(request.url()));
    match given {
        None => Err(error(
            401,
            "this console needs its token: open the address it printed at start (…/?token=…), \
             or send Authorization: Bearer TOKEN",
        )),
        // Compare every byte, so the time taken does not say how much of a guess was right.
        Some(g)
            if g.len() == expected.len()
                && g.bytes()
                    .zip(expected.bytes())
                    .fold(0u8, |acc, (a, b)| acc | (a ^ b))
                    == 0 =>
        {
            Ok(())
        }
        Some(_) => Err(error(403, "wrong console token")),
    }
}

fn handle(mut request: Request, shared: &Shared) {
    if let Err(denied) = authorised(&request, shared) {
        let _ = request.respond(denied);
        return;
    }
    let path = request.url().split('?').next().unwrap_or("/").to_string();
    let method = request.method().clone();
    let response = match (method, path.as_str()) {
        (Method::Get, "/") | (Method::Get, "/index.html") => Response::from_string(PAGE)
            .with_header(header("Content-Type", "text/html; charset=utf-8"))
            .with_header(header("Cache-Control", "no-store")),
        (Method::Get, "/state") => {
            let (seq, json) = {
                let l = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
                (l.seq, Arc::clone(&l.json))
            };
            if seq == 0 {
                let _ = request.respond(error(503, "the episode has not started yet"));
                return;
            }
            Response::from_string(json.as_str())
                .with_header(header("Content-Type", "application/json"))
                .with_header(header("Cache-Control", "no-store"))
        }
        (Method::Get, "/events") => {
            stream_events(request, shared);
            return;
        }
        (Method::Post, "/api/answer") | (Method::Post, "/api/done") => {
            press(&mut request, &path, shared)
        }
        (_, "/" | "/index.html" | "/state" | "/events") => error(405, format!("{path} takes GET")),
        (_, "/api/answer" | "/api/done") => error(405, format!("{path} takes POST")),
        _ => error(404, format!("no such page: {path}")),
    };
    let _ = request.respond(response);
}

/// A button press: checked here as far as the request alone tells, then judged by the episode.
fn press(request: &mut Request, path: &str, shared: &Shared) -> Response<std::io::Cursor<Vec<u8>>> {
    if request.body_length().is_some_and(|n| n > MAX_BODY) {
        return error(413, format!("a press is at most {MAX_BODY} bytes"));
    }
    let mut body = Vec::new();
    if let Err(e) = request
        .as_reader()
        .take(MAX_BODY as u64 + 1)
        .read_to_end(&mut body)
    {
        return error(400, format!("cannot read the request body: {e}"));
    }
    if body.len() > MAX_BODY {
        return error(413, format!("a press is at most {MAX_BODY} bytes"));
    }
    let kind = if path == "/api/answer" {
        PressKind::Answer
    } else {
        PressKind::Done
    };
    let press = match parse_press(kind, &body, &shared.task_ids) {
        Ok(press) => press,
        Err(e @ BodyError::TooLarge) => return error(413, e.to_string()),
        Err(e @ BodyError::Malformed { .. }) => return error(400, e.to_string()),
        Err(e @ BodyError::UnknownTask(_)) => return error(404, e.to_string()),
    };
    let sender = shared.presses.lock().ok().and_then(|p| p.clone());
    let Some(sender) = sender else {
        return error(
            409,
            "the worker here is not played from the console (start the episode with --human \
             console), or the episode is over",
        );
    };
    let (reply, verdict) = mpsc::channel();
    if sender.send(Pressed::new(press, reply)).is_err() {
        return error(409, "the episode is over");
    }
    match verdict.recv_timeout(VERDICT_WAIT) {
        Ok(Ok(what)) => json_response(200, serde_json::json!({ "ok": what })),
        Ok(Err(Refusal::Conflict(why))) => error(409, why),
        Ok(Err(Refusal::Unavailable(why))) => error(503, why),
        Err(mpsc::RecvTimeoutError::Timeout) => error(
            503,
            format!(
                "the episode did not take the press within {} s",
                VERDICT_WAIT.as_secs()
            ),
        ),
        Err(mpsc::RecvTimeoutError::Disconnected) => error(409, "the episode is over"),
    }
}

/// Server-sent events: the latest snapshot at once, then each new one, until the console
/// closes or the browser goes away.
fn stream_events(request: Request, shared: &Shared) {
    let mut out = request.into_writer();
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n\
                Connection: close\r\nX-Accel-Buffering: no\r\n\r\nretry: 500\n\n";
    if out
        .write_all(head.as_bytes())
        .and_then(|()| out.flush())
        .is_err()
    {
        return;
    }
    let mut sent = 0u64;
    loop {
        let next = {
            let mut latest = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
            while latest.seq == sent && !shared.closing.load(Ordering::Relaxed) {
                let (guard, wait) = shared
                    .changed
                    .wait_timeout(latest, KEEPALIVE)
                    .unwrap_or_else(|e| e.into_inner());
                latest = guard;
                if wait.timed_out() {
                    break;
                }
            }
            if shared.closing.load(Ordering::Relaxed) {
                None
            } else if latest.seq == sent {
                Some(None)
            } else {
                sent = latest.seq;
                Some(Some(Arc::clone(&latest.json)))
            }
        };
        let written = match next {
            None => return,
            Some(None) => out.write_all(b": keep-alive\n\n"),
            Some(Some(json)) => write!(out, "id: {sent}\ndata: {json}\n\n"),
        };
        if written.and_then(|()| out.flush()).is_err() {
            return;
        }
    }
}
