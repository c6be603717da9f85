//! The console's HTTP server: the page, its state as JSON, the state pushed as server-sent
//! events, and the worker's buttons as POSTs.
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page (`/?token=T` sets the token's cookie and redirects to `/`) |
//! | `GET /state` | the latest [`Snapshot`](super::Snapshot) |
//! | `GET /events` | every snapshot as it is published (`text/event-stream`) |
//! | `POST /api/answer` | `{"task": "t01", "accept": false}` |
//! | `POST /api/done` | `{"task": "t02"}` |
//!
//! A fixed set of threads, whatever the clients do:
//!
//! - **the door** accepts connections and reads each request head without blocking, all
//!   connections in one loop. A head must come whole within [`http::MAX_HEAD`] bytes and
//!   [`REQUEST_TIME`]; at most [`MAX_WAITING`] connections wait for theirs, and beyond that
//!   the oldest is dropped. The head then passes [`http::Gate`] (token, origin, body length)
//!   there and then, so a refused request costs no thread and no read of its body.
//! - **[`WORKERS`] workers** take the admitted requests from a queue of [`QUEUE`]: they read
//!   a press's body (within the same deadline), wait for the episode's verdict and answer.
//!   A full queue is a 503.
//! - **the events thread** writes each snapshot to every open event stream (at most
//!   [`MAX_STREAMS`]) without blocking: a stream that cannot take more gets the latest
//!   snapshot once it drains, and one stuck for [`STALLED`] is closed.

use std::collections::VecDeque;
use std::io::{ErrorKind, Read as _, Write as _};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tandem_agents::human::buttons::{
    BodyError, ChannelButtons, MAX_PRESS_BODY, PressKind, Pressed, Refusal, parse_press,
};
use tandem_core::task::TaskSet;

use super::http::{self, Admission, Gate, Parsed, Route};

/// How long a press waits for the episode's verdict.
const VERDICT_WAIT: Duration = Duration::from_secs(2);
/// An event stream with nothing new sends a comment this often, so proxies keep it open and
/// a closed tab is noticed.
const KEEPALIVE: Duration = Duration::from_secs(10);
/// A request's head and body must have arrived this long after the connection opened.
pub const REQUEST_TIME: Duration = Duration::from_secs(10);
/// Connections waiting for their request head, at most.
pub const MAX_WAITING: usize = 256;
/// Threads answering admitted requests.
pub const WORKERS: usize = 4;
/// Admitted requests waiting for a worker, at most.
pub const QUEUE: usize = 32;
/// Open event streams, at most (a tablet or two, and a few stale tabs).
pub const MAX_STREAMS: usize = 16;
/// An event stream that takes nothing for this long is closed.
const STALLED: Duration = Duration::from_secs(30);
/// A refused request's unread body is read and dropped for at most this long and this many
/// bytes before the connection closes, so the client reads the refusal rather than a reset.
const DRAIN_TIME: Duration = Duration::from_millis(500);
const DRAIN_BYTES: usize = 256 * 1024;
/// How long the door sleeps when no waiting connection moved.
const DOOR_NAP: Duration = Duration::from_millis(5);
/// A response's write may take this long.
const WRITE_TIME: Duration = Duration::from_secs(5);

const PAGE: &str = include_str!("page.html");

#[derive(Clone, Debug)]
pub struct ConsoleConfig {
    pub addr: SocketAddr,
    /// Required on every request when set: the cookie the page's address sets
    /// (`/?token=TOKEN`), or `Authorization: Bearer TOKEN`. Listening beyond loopback without
    /// one is refused.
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

/// The latest published state, and the event streams the events thread has yet to take.
struct Latest {
    seq: u64,
    json: Arc<String>,
    new_streams: Vec<TcpStream>,
}

struct Shared {
    latest: Mutex<Latest>,
    changed: Condvar,
    closing: AtomicBool,
    /// Open event streams, counted by the door before it hands one over.
    streams: AtomicUsize,
    /// Where presses go; `None` when the worker is simulated (the page only watches).
    presses: Mutex<Option<mpsc::Sender<Pressed>>>,
    task_ids: Vec<String>,
    gate: Gate,
}

/// A running console. Dropping it (or [`Console::close`]) stops the server and ends every
/// event stream.
pub struct Console {
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    addr: SocketAddr,
}

fn token_ok(token: &str) -> bool {
    (8..=128).contains(&token.len())
        && token
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.~".contains(&b))
}

fn spawn(name: &str, f: impl FnOnce() + Send + 'static) -> Result<JoinHandle<()>, String> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .map_err(|e| e.to_string())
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
        let bind_error = |reason: String| ConsoleError::Bind {
            addr: config.addr,
            reason,
        };
        let listener = TcpListener::bind(config.addr).map_err(|e| bind_error(e.to_string()))?;
        let addr = listener
            .local_addr()
            .map_err(|e| bind_error(e.to_string()))?;
        let (sender, receiver) = mpsc::channel();
        let shared = Arc::new(Shared {
            latest: Mutex::new(Latest {
                seq: 0,
                json: Arc::new("{}".into()),
                new_streams: Vec::new(),
            }),
            changed: Condvar::new(),
            closing: AtomicBool::new(false),
            streams: AtomicUsize::new(0),
            presses: Mutex::new(buttons.then_some(sender)),
            task_ids: set.tasks.iter().map(|t| t.id.clone()).collect(),
            gate: Gate {
                token: config.token.clone(),
                addr,
                max_body: MAX_PRESS_BODY,
            },
        });
        let (jobs, queue) = mpsc::sync_channel::<Job>(QUEUE);
        let queue = Arc::new(Mutex::new(queue));
        // The workers are not joined at the end: one may be waiting out a slow client's
        // deadline, and each ends by itself once the door has closed its queue.
        for _ in 0..WORKERS {
            let (queue, shared) = (Arc::clone(&queue), Arc::clone(&shared));
            spawn("console-worker", move || work(&queue, &shared)).map_err(bind_error)?;
        }
        let events = Arc::clone(&shared);
        let events = spawn("console-events", move || stream_events(&events)).map_err(bind_error)?;
        let door = Arc::clone(&shared);
        let door = spawn("console-door", move || serve_door(&listener, jobs, &door))
            .map_err(bind_error)?;
        let threads = vec![door, events];
        let console = Console {
            shared,
            threads,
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

    fn base_url(&self) -> String {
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
        format!("http://{host}:{}/", self.addr.port())
    }

    /// The page's address, with the token when one is needed: opening it sets the token's
    /// cookie and lands on `/`.
    pub fn url(&self) -> String {
        match &self.shared.gate.token {
            Some(t) => format!("{}?token={t}", self.base_url()),
            None => self.base_url(),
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
        // The door may be blocked in accept: a connection of our own wakes it.
        let mut wake = self.addr;
        if wake.ip().is_unspecified() {
            wake.set_ip(if wake.is_ipv4() {
                std::net::Ipv4Addr::LOCALHOST.into()
            } else {
                std::net::Ipv6Addr::LOCALHOST.into()
            });
        }
        let woke = TcpStream::connect_timeout(&wake, Duration::from_secs(1)).is_ok();
        for thread in self.threads.drain(..) {
            // Without the wake-up the door would never return: leave the threads be.
            if woke {
                let _ = thread.join();
            }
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
    // A poisoned lock means a thread panicked mid-read; the state itself is whole.
    let mut latest = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
    latest.seq += 1;
    latest.json = Arc::new(json);
    let seq = latest.seq;
    drop(latest);
    shared.changed.notify_all();
    seq
}

/// An admitted request, for a worker.
struct Job {
    stream: TcpStream,
    route: Route,
    /// Bytes of the body that came with the head.
    body: Vec<u8>,
    deadline: Instant,
}

/// A connection at the door.
struct Waiting {
    stream: TcpStream,
    buf: Vec<u8>,
    deadline: Instant,
    /// Refused: its response is sent, and what it still sends is read and dropped until then.
    draining: Option<(Instant, usize)>,
}

/// Writes a small response on a non-blocking socket as far as it goes: a refusal is a few
/// hundred bytes, which a fresh connection's send buffer always takes.
fn send_now(stream: &mut TcpStream, bytes: &[u8]) {
    let _ = stream.write_all(bytes);
}

/// Refuses a waiting connection: sends the reason, ends our side and drains theirs.
fn refuse(w: &mut Waiting, status: u16, reason: &str) {
    send_now(&mut w.stream, &http::error(status, reason));
    let _ = w.stream.shutdown(Shutdown::Write);
    w.draining = Some((Instant::now() + DRAIN_TIME, DRAIN_BYTES));
}

/// What one look at a waiting connection found.
enum Step {
    /// Nothing new.
    Idle,
    /// Bytes came (or a refusal was sent); it stays.
    Moved,
    /// It is done with: answered, handed over, or gone.
    Gone,
}

/// The door: accepts connections and reads their heads, all in this one thread.
fn serve_door(listener: &TcpListener, jobs: mpsc::SyncSender<Job>, shared: &Shared) {
    let mut waiting: VecDeque<Waiting> = VecDeque::new();
    let mut chunk = vec![0u8; 4096];
    let mut blocking = None;
    while !shared.closing.load(Ordering::Relaxed) {
        // Nobody waiting: block in accept. Otherwise take what is there and go on.
        let want_blocking = waiting.is_empty();
        if blocking != Some(want_blocking) {
            if listener.set_nonblocking(!want_blocking).is_err() {
                return;
            }
            blocking = Some(want_blocking);
        }
        let mut moved = false;
        loop {
            match listener.accept() {
                Ok((stream, _)) => {
                    moved = true;
                    if shared.closing.load(Ordering::Relaxed) {
                        return;
                    }
                    if stream.set_nonblocking(true).is_err() {
                        continue;
                    }
                    let _ = stream.set_nodelay(true);
                    if waiting.len() >= MAX_WAITING {
                        // The oldest has had the longest to send its head.
                        waiting.pop_front();
                    }
                    waiting.push_back(Waiting {
                        stream,
                        buf: Vec::new(),
                        deadline: Instant::now() + REQUEST_TIME,
                        draining: None,
                    });
                    if want_blocking {
                        break;
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                // Out of file descriptors and the like: let the waiting ones finish first.
                Err(_) => {
                    std::thread::sleep(DOOR_NAP);
                    break;
                }
            }
        }
        let now = Instant::now();
        waiting.retain_mut(|w| match look(w, &mut chunk, now, &jobs, shared) {
            Step::Idle => true,
            Step::Moved => {
                moved = true;
                true
            }
            Step::Gone => {
                moved = true;
                false
            }
        });
        if !moved && !waiting.is_empty() {
            std::thread::sleep(DOOR_NAP);
        }
    }
}

fn look(
    w: &mut Waiting,
    chunk: &mut [u8],
    now: Instant,
    jobs: &mpsc::SyncSender<Job>,
    shared: &Shared,
) -> Step {
    if let Some((until, left)) = w.draining {
        let n = chunk.len().min(left.max(1));
        return match w.stream.read(&mut chunk[..n]) {
            Ok(0) => Step::Gone,
            Ok(n) if n >= left || now > until => Step::Gone,
            Ok(n) => {
                w.draining = Some((until, left - n));
                Step::Moved
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock && now <= until => Step::Idle,
            Err(_) => Step::Gone,
        };
    }
    if now > w.deadline {
        refuse(
            w,
            408,
            &format!(
                "the request did not arrive within {} s",
                REQUEST_TIME.as_secs()
            ),
        );
        return Step::Moved;
    }
    let before = w.buf.len();
    match w.stream.read(chunk) {
        Ok(0) => return Step::Gone,
        Ok(n) => w.buf.extend_from_slice(&chunk[..n]),
        Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted => {
            return Step::Idle;
        }
        Err(_) => return Step::Gone,
    }
    // Only the new bytes can end the head: a head sent a byte at a time is not searched
    // again from its start each time.
    let ended = w.buf[before.saturating_sub(3)..]
        .windows(4)
        .any(|b| b == b"\r\n\r\n");
    if !ended && w.buf.len() <= http::MAX_HEAD {
        return Step::Moved;
    }
    let (head, body_at) = match http::parse_head(&w.buf) {
        Ok(Parsed::Partial) => return Step::Moved,
        Ok(Parsed::Complete(head, at)) => (head, at),
        Err(refused) => {
            refuse(w, refused.status, &refused.reason);
            return Step::Moved;
        }
    };
    let route = match shared.gate.admit(&head) {
        Admission::Route(route) => route,
        Admission::SetCookie => {
            let cookie = shared.gate.set_cookie().unwrap_or_default();
            send_now(
                &mut w.stream,
                &http::response(
                    303,
                    "text/plain; charset=utf-8",
                    &[("Location", "/"), ("Set-Cookie", &cookie)],
                    b"the token is now in a cookie: on to /\n",
                ),
            );
            let _ = w.stream.shutdown(Shutdown::Write);
            w.draining = Some((Instant::now() + DRAIN_TIME, DRAIN_BYTES));
            return Step::Moved;
        }
        Admission::Refused(refused) => {
            refuse(w, refused.status, &refused.reason);
            return Step::Moved;
        }
    };
    let Ok(stream) = w.stream.try_clone() else {
        return Step::Gone;
    };
    if route == Route::Events {
        return open_stream(w, stream, shared);
    }
    let job = Job {
        stream,
        route,
        body: w.buf.split_off(body_at),
        deadline: w.deadline,
    };
    match jobs.try_send(job) {
        Ok(()) => Step::Gone,
        Err(mpsc::TrySendError::Full(_)) => {
            refuse(w, 503, "the console is busy: try again");
            Step::Moved
        }
        Err(mpsc::TrySendError::Disconnected(_)) => Step::Gone,
    }
}

/// Hands an admitted event stream to the events thread, if there is room.
fn open_stream(w: &mut Waiting, stream: TcpStream, shared: &Shared) -> Step {
    let open = shared.streams.fetch_add(1, Ordering::Relaxed);
    if open >= MAX_STREAMS {
        shared.streams.fetch_sub(1, Ordering::Relaxed);
        refuse(
            w,
            503,
            &format!("at most {MAX_STREAMS} pages may watch at once: close another"),
        );
        return Step::Moved;
    }
    let mut latest = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
    latest.new_streams.push(stream);
    drop(latest);
    shared.changed.notify_all();
    Step::Gone
}

/// A worker: answers admitted requests until the door closes.
fn work(queue: &Mutex<mpsc::Receiver<Job>>, shared: &Shared) {
    loop {
        let job = {
            let queue = queue.lock().unwrap_or_else(|e| e.into_inner());
            queue.recv()
        };
        let Ok(job) = job else {
            return;
        };
        answer(job, shared);
    }
}

fn answer(job: Job, shared: &Shared) {
    let Job {
        mut stream,
        route,
        body,
        deadline,
    } = job;
    if stream.set_nonblocking(false).is_err() {
        return;
    }
    let _ = stream.set_write_timeout(Some(WRITE_TIME));
    let response = match route {
        Route::Page => http::response(
            200,
            "text/html; charset=utf-8",
            // The buttons must not be clickable through another site's frame; the page's own
            // presses keep their Origin.
            &[
                ("X-Frame-Options", "DENY"),
                ("Referrer-Policy", "same-origin"),
            ],
            PAGE.as_bytes(),
        ),
        Route::State => {
            let (seq, json) = {
                let l = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
                (l.seq, Arc::clone(&l.json))
            };
            if seq == 0 {
                http::error(503, "the episode has not started yet")
            } else {
                http::response(200, "application/json", &[], json.as_bytes())
            }
        }
        Route::Answer(length) | Route::Done(length) => {
            let kind = if matches!(route, Route::Answer(_)) {
                PressKind::Answer
            } else {
                PressKind::Done
            };
            match read_body(&mut stream, body, length, deadline) {
                Ok(body) => press(kind, &body, shared),
                Err(response) => response,
            }
        }
        // The door hands event streams to the events thread.
        Route::Events => return,
    };
    let _ = stream.write_all(&response);
    let _ = stream.flush();
}

/// The rest of a body of `length` bytes, by the request's deadline.
fn read_body(
    stream: &mut TcpStream,
    mut body: Vec<u8>,
    length: usize,
    deadline: Instant,
) -> Result<Vec<u8>, Vec<u8>> {
    body.truncate(length);
    let mut chunk = [0u8; 1024];
    while body.len() < length {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || stream.set_read_timeout(Some(left)).is_err() {
            return Err(http::error(408, "the press did not arrive in time"));
        }
        let want = (length - body.len()).min(chunk.len());
        match stream.read(&mut chunk[..want]) {
            Ok(0) => return Err(http::error(400, "the body ended before its Content-Length")),
            Ok(n) => body.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return Err(http::error(408, "the press did not arrive in time"));
            }
            Err(e) => return Err(http::error(400, &format!("cannot read the body: {e}"))),
        }
    }
    Ok(body)
}

/// A button press: checked here as far as the request alone tells, then judged by the episode.
fn press(kind: PressKind, body: &[u8], shared: &Shared) -> Vec<u8> {
    let press = match parse_press(kind, body, &shared.task_ids) {
        Ok(press) => press,
        Err(e @ BodyError::TooLarge) => return http::error(413, &e.to_string()),
        Err(e @ BodyError::Malformed { .. }) => return http::error(400, &e.to_string()),
        Err(e @ BodyError::UnknownTask(_)) => return http::error(404, &e.to_string()),
    };
    let sender = shared.presses.lock().ok().and_then(|p| p.clone());
    let Some(sender) = sender else {
        return http::error(
            409,
            "the worker here is not played from the console (start the episode with --human \
             console), or the episode is over",
        );
    };
    let (reply, verdict) = mpsc::channel();
    if sender.send(Pressed::new(press, reply)).is_err() {
        return http::error(409, "the episode is over");
    }
    match verdict.recv_timeout(VERDICT_WAIT) {
        Ok(Ok(what)) => http::json(200, &serde_json::json!({ "ok": what })),
        Ok(Err(Refusal::Conflict(why))) => http::error(409, &why),
        Ok(Err(Refusal::Unavailable(why))) => http::error(503, &why),
        Err(mpsc::RecvTimeoutError::Timeout) => http::error(
            503,
            &format!(
                "the episode did not take the press within {} s",
                VERDICT_WAIT.as_secs()
            ),
        ),
        Err(mpsc::RecvTimeoutError::Disconnected) => http::error(409, "the episode is over"),
    }
}

/// One open event stream: what it still has to take, and the last snapshot it was given.
struct EventStream {
    stream: TcpStream,
    out: Vec<u8>,
    written: usize,
    seq: u64,
    /// When it last took bytes, or was last given some.
    active: Instant,
}

impl EventStream {
    /// Writes what it can without blocking; `false` when the stream is closed or stuck.
    fn flush(&mut self, now: Instant) -> bool {
        while self.written < self.out.len() {
            match self.stream.write(&self.out[self.written..]) {
                Ok(0) => return false,
                Ok(n) => {
                    self.written += n;
                    self.active = now;
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    return now.duration_since(self.active) < STALLED;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => return false,
            }
        }
        self.out.clear();
        self.written = 0;
        true
    }

    fn idle(&self) -> bool {
        self.written >= self.out.len()
    }
}

/// Server-sent events: each stream gets the latest snapshot at once, then each new one, until
/// the console closes or the browser goes away. A stream still taking an older snapshot is
/// given only the latest once it has taken that.
fn stream_events(shared: &Shared) {
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n\
                Connection: close\r\nX-Accel-Buffering: no\r\n\r\nretry: 500\n\n";
    let mut streams: Vec<EventStream> = Vec::new();
    loop {
        let (seq, json, fresh) = {
            let mut latest = shared.latest.lock().unwrap_or_else(|e| e.into_inner());
            // Work now: a new stream, a snapshot an idle stream has not had, or closing.
            let due = |l: &Latest| {
                !l.new_streams.is_empty()
                    || shared.closing.load(Ordering::Relaxed)
                    || streams.iter().any(|s| s.idle() && s.seq < l.seq)
            };
            if !due(&latest) {
                // A stream that could not take everything is retried soon; otherwise only
                // keep-alives are due.
                let wait = if streams.iter().any(|s| !s.idle()) {
                    Duration::from_millis(20)
                } else {
                    KEEPALIVE
                };
                latest = shared
                    .changed
                    .wait_timeout_while(latest, wait, |l| !due(l))
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
            (
                latest.seq,
                Arc::clone(&latest.json),
                std::mem::take(&mut latest.new_streams),
            )
        };
        if shared.closing.load(Ordering::Relaxed) {
            return;
        }
        let now = Instant::now();
        for stream in fresh {
            if stream.set_nonblocking(true).is_err() {
                shared.streams.fetch_sub(1, Ordering::Relaxed);
                continue;
            }
            streams.push(EventStream {
                stream,
                out: head.as_bytes().to_vec(),
                written: 0,
                seq: 0,
                active: now,
            });
        }
        streams.retain_mut(|s| {
            if s.idle() {
                if s.seq < seq {
                    s.out = format!("id: {seq}\ndata: {json}\n\n").into_bytes();
                    s.seq = seq;
                    s.active = now;
                } else if now.duration_since(s.active) >= KEEPALIVE {
                    s.out = b": keep-alive\n\n".to_vec();
                    s.active = now;
                }
            }
            let open = s.flush(now);
            if !open {
                shared.streams.fetch_sub(1, Ordering::Relaxed);
            }
            open
        });
    }
}
