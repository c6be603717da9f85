//! The worker's console, end to end: `tandem run --human console --console` serves the page,
//! headless Chromium (Debian's `chromium` and `chromium-driver`, driven over WebDriver) plays
//! the worker, and the journal shows what the executive saw.
//!
//! Without Chromium the browser test says so and passes, unless `TANDEM_REQUIRE_BROWSER=1`
//! (`.ci/run` installs both packages and sets it). The HTTP tests need no browser.

use std::io::{BufRead as _, BufReader, Read as _, Write as _};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use serde_json::{Value, json};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(60)))
        .build()
        .into()
}

/// Sends a request; returns the status and the body as JSON (or as a JSON string).
fn http(method: &str, url: &str, body: Option<&str>, headers: &[(&str, &str)]) -> (u16, Value) {
    let agent = agent();
    let result = match (method, body) {
        ("GET", _) => {
            let mut r = agent.get(url);
            for (k, v) in headers {
                r = r.header(*k, *v);
            }
            r.call()
        }
        ("DELETE", _) => agent.delete(url).call(),
        (_, body) => {
            let mut r = agent.post(url).header("Content-Type", "application/json");
            for (k, v) in headers {
                r = r.header(*k, *v);
            }
            r.send(body.unwrap_or("{}"))
        }
    };
    let mut response = result.unwrap_or_else(|e| panic!("{method} {url}: {e}"));
    let status = response.status().as_u16();
    let text = response
        .body_mut()
        .read_to_string()
        .unwrap_or_else(|e| panic!("{method} {url}: reading the body: {e}"));
    let value = serde_json::from_str(&text).unwrap_or(Value::String(text));
    (status, value)
}

/// `host:port` of a console's address.
fn authority(url: &str) -> String {
    url.trim_start_matches("http://")
        .split(['/', '?'])
        .next()
        .expect("an authority")
        .to_string()
}

/// A reply read off the wire: status, head and body.
struct Raw {
    status: u16,
    head: String,
    body: String,
}

impl Raw {
    fn header(&self, name: &str) -> Option<&str> {
        self.head.lines().find_map(|l| {
            let (n, v) = l.split_once(':')?;
            n.eq_ignore_ascii_case(name).then_some(v.trim())
        })
    }
}

/// Reads a whole reply (the console closes every connection after its reply).
fn read_reply(stream: &mut TcpStream) -> Raw {
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .expect("timeout");
    // Up to the close; a reset after the reply (the console dropped what we still sent)
    // ends it too.
    let mut bytes = Vec::new();
    let mut chunk = [0u8; 4096];
    loop {
        match stream.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => bytes.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                assert!(!bytes.is_empty(), "no reply: {e}");
                break;
            }
        }
    }
    let text = String::from_utf8_lossy(&bytes).to_string();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("not an HTTP reply: {text:?}"));
    Raw {
        status,
        head: head.to_string(),
        body: body.to_string(),
    }
}

/// One request, exactly as given (so that its headers are the test's, not a client's), over
/// a fresh connection.
fn raw(host: &str, request: &str) -> Raw {
    let mut stream = TcpStream::connect(host).expect("connect");
    stream.write_all(request.as_bytes()).expect("send");
    read_reply(&mut stream)
}

/// A `tandem run` with the console, and the console's address.
struct Episode {
    child: Child,
    url: String,
    stderr: std::sync::mpsc::Receiver<String>,
}

impl Episode {
    fn start(extra: &[&str]) -> Episode {
        let mut child = Command::new(env!("CARGO_BIN_EXE_tandem"))
            .args(["run", "tasks/wall.toml", "--no-rrd", "--json"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("tandem starts");
        let stderr = child.stderr.take().expect("piped stderr");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                eprintln!("tandem: {line}");
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let deadline = Instant::now() + Duration::from_secs(30);
        let url = loop {
            let line = rx
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .expect("tandem prints the console's address");
            if let Some(url) = line.strip_prefix("console: http") {
                break format!("http{url}");
            }
        };
        Episode {
            child,
            url,
            stderr: rx,
        }
    }

    /// Waits for the exit and returns the status and the JSON report.
    fn finish(mut self) -> (std::process::ExitStatus, Value) {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            if let Some(status) = self.child.try_wait().expect("wait") {
                let mut out = String::new();
                use std::io::Read as _;
                self.child
                    .stdout
                    .take()
                    .expect("piped stdout")
                    .read_to_string(&mut out)
                    .expect("stdout");
                let report = serde_json::from_str(out.trim()).unwrap_or(Value::Null);
                return (status, report);
            }
            assert!(Instant::now() < deadline, "tandem did not exit");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Episode {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        while self.stderr.try_recv().is_ok() {}
    }
}

fn journal_lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .expect("the journal")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a journal line is JSON"))
        .collect()
}

/// The state once the episode has published one (503 before).
fn first_state(url: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let (status, state) = http("GET", url, None, &[]);
        if status == 200 {
            return state;
        }
        assert_eq!(status, 503, "{state}");
        assert!(Instant::now() < deadline, "no state");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Bad presses get a 4xx and a reason, decided from the request's head before its body is
/// read: a malformed or unknown press, a body too large, a press from another origin. A
/// console beyond loopback needs a token.
#[test]
fn the_console_refuses_bad_requests_with_a_reason() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("console-http");
    std::fs::create_dir_all(&dir).expect("dir");
    let journal = dir.join("journal.jsonl");
    let episode = Episode::start(&[
        "--human",
        "console",
        "--console",
        "127.0.0.1:0",
        "--console-hold",
        "0",
        "--max-time",
        "20",
        "--journal",
        journal.to_str().expect("utf-8 path"),
    ]);
    let url = episode.url.clone();
    let host = authority(&url);
    let origin = format!("http://{host}");
    let state = first_state(&format!("{url}state"));
    assert_eq!(state["job"], "wall");
    assert_eq!(
        state["buttons"], true,
        "a played worker's buttons are taken"
    );
    let (status, page) = http("GET", &url, None, &[]);
    assert_eq!(status, 200);
    assert!(page.as_str().is_some_and(|p| p.contains("id=\"gantt\"")));
    let cases: [(&str, &str, u16, &str); 7] = [
        ("/api/answer", "not json", 400, "must be JSON"),
        ("/api/answer", r#"{"task": "t01"}"#, 400, "accept"),
        (
            "/api/answer",
            r#"{"task": "t99", "accept": true}"#,
            404,
            "no task `t99`",
        ),
        (
            "/api/done",
            r#"{"task": "t00"}"#,
            409,
            "not the worker's task",
        ),
        (
            "/api/answer",
            r#"{"task": "t02", "accept": true}"#,
            409,
            "not offered",
        ),
        (
            "/api/done",
            r#"{"task": "t01", "extra": 1}"#,
            400,
            "unknown field",
        ),
        ("/nowhere", "{}", 404, "no such page"),
    ];
    for (path, body, code, reason) in cases {
        let (status, reply) = http(
            "POST",
            &format!("{url}{}", &path[1..]),
            Some(body),
            &[("Origin", &origin)],
        );
        let error = reply["error"].as_str().unwrap_or_default().to_string();
        assert_eq!(status, code, "{path} {body}: {reply}");
        assert!(
            error.contains(reason),
            "{path} {body}: `{error}` lacks `{reason}`"
        );
    }
    let (status, _) = http("GET", &format!("{url}api/done"), None, &[]);
    assert_eq!(status, 405);

    // Presses only from the console's own page: another origin, a page served under another
    // name (DNS rebinding), or no origin at all is refused before the press is read.
    let body = r#"{"task": "t01"}"#;
    for (headers, why) in [
        (
            "Origin: http://evil.example\r\n".to_string(),
            "another origin",
        ),
        (
            "Referer: http://evil.example/page\r\n".to_string(),
            "another origin",
        ),
        ("Origin: null\r\n".to_string(), "another origin"),
        (String::new(), "no Origin"),
    ] {
        let reply = raw(
            &host,
            &format!(
                "POST /api/done HTTP/1.1\r\nHost: {host}\r\n{headers}Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
                body.len()
            ),
        );
        assert_eq!(reply.status, 403, "{headers:?}: {}", reply.body);
        assert!(reply.body.contains(why), "{headers:?}: {}", reply.body);
    }
    let port = host.rsplit_once(':').expect("a port").1;
    let rebound = raw(
        &host,
        &format!(
            "POST /api/done HTTP/1.1\r\nHost: evil.example:{port}\r\nOrigin: http://evil.example:{port}\r\nContent-Length: {}\r\n\r\n{body}",
            body.len()
        ),
    );
    assert_eq!(rebound.status, 403, "{}", rebound.body);
    // The page's own origin, by Referer alone, gets to the episode's verdict.
    let robots = r#"{"task": "t00"}"#;
    let own = raw(
        &host,
        &format!(
            "POST /api/done HTTP/1.1\r\nHost: {host}\r\nReferer: {origin}/\r\nContent-Length: {}\r\n\r\n{robots}",
            robots.len()
        ),
    );
    assert_eq!(own.status, 409, "{}", own.body);
    assert!(own.body.contains("not the worker's task"), "{}", own.body);

    // A 10 MB body is refused by its Content-Length: the reply comes when 64 KiB of it have
    // been sent, and the connection closes.
    let mut stream = TcpStream::connect(&host).expect("connect");
    let head = format!(
        "POST /api/answer HTTP/1.1\r\nHost: {host}\r\nOrigin: {origin}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        10 * 1024 * 1024
    );
    stream.write_all(head.as_bytes()).expect("send the head");
    stream.write_all(&[b' '; 64 * 1024]).expect("send 64 KiB");
    let reply = read_reply(&mut stream);
    assert_eq!(reply.status, 413, "{}", reply.body);
    assert!(reply.body.contains("at most 4096 bytes"), "{}", reply.body);
    // A head beyond 8 KiB is refused too, and so is a body without a length.
    let long = raw(
        &host,
        &format!(
            "GET / HTTP/1.1\r\nHost: {host}\r\nX-Padding: {}\r\n\r\n",
            "a".repeat(10_000)
        ),
    );
    assert_eq!(long.status, 431, "{}", long.body);
    let chunked = raw(
        &host,
        &format!(
            "POST /api/done HTTP/1.1\r\nHost: {host}\r\nOrigin: {origin}\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n"
        ),
    );
    assert_eq!(chunked.status, 411, "{}", chunked.body);
    drop(episode);

    // Beyond loopback without a token: refused before anything listens.
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["run", "--no-rrd", "--no-journal", "--console", "0.0.0.0:0"])
        .env_remove("TANDEM_CONSOLE_TOKEN")
        .output()
        .expect("tandem runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("without a token"));
}

/// With a token, the printed address opens the page once: `/?token=T` sets an HttpOnly,
/// SameSite=Strict cookie and redirects to `/`; from then on the cookie (or an
/// `Authorization: Bearer` header) carries the token, and no API URL may.
#[test]
fn the_token_opens_the_page_and_then_lives_in_a_cookie() {
    let token = "s3cret-token";
    let episode = Episode::start(&[
        "--console",
        "127.0.0.1:0",
        "--console-token",
        token,
        "--console-hold",
        "0",
        "--max-time",
        "10",
        "--no-journal",
    ]);
    assert!(episode.url.ends_with(&format!("/?token={token}")));
    let host = authority(&episode.url);
    let base = format!("http://{host}/");
    let get = |path: &str, headers: &str| {
        raw(
            &host,
            &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\n{headers}\r\n"),
        )
    };

    let opened = get(&format!("/?token={token}"), "");
    assert_eq!(opened.status, 303, "{}", opened.body);
    assert_eq!(opened.header("Location"), Some("/"));
    let set_cookie = opened.header("Set-Cookie").expect("a cookie").to_string();
    for attribute in ["HttpOnly", "SameSite=Strict", "Path=/"] {
        assert!(set_cookie.contains(attribute), "{set_cookie}");
    }
    let cookie = set_cookie
        .split(';')
        .next()
        .expect("name=value")
        .to_string();
    assert!(cookie.ends_with(&format!("={token}")), "{cookie}");
    let with_cookie = format!("Cookie: {cookie}\r\n");

    let page = get("/", &with_cookie);
    assert_eq!(page.status, 200);
    assert!(page.body.contains("id=\"gantt\""));
    assert_eq!(page.header("X-Frame-Options"), Some("DENY"));
    assert_eq!(get("/", "").status, 401);
    assert_eq!(get("/?token=wrong-token", "").status, 403);
    assert!(
        get("/?token=wrong-token", "")
            .header("Set-Cookie")
            .is_none()
    );
    assert_eq!(get("/state", "").status, 401);
    let stale = get("/state", "Cookie: tandem_console_1=x; other=y\r\n");
    assert_eq!(
        stale.status, 401,
        "another port's cookie is another console's"
    );
    let port = host.rsplit_once(':').expect("a port").1;
    let wrong = get(
        "/state",
        &format!("Cookie: tandem_console_{port}=wrong-token\r\n"),
    );
    assert_eq!(wrong.status, 403);

    // The state with the cookie (or the header), once the episode has published one.
    let deadline = Instant::now() + Duration::from_secs(20);
    let state = loop {
        let reply = get("/state", &with_cookie);
        if reply.status == 200 {
            break reply;
        }
        assert_eq!(reply.status, 503, "{}", reply.body);
        assert!(Instant::now() < deadline, "no state");
        std::thread::sleep(Duration::from_millis(50));
    };
    let state: Value = serde_json::from_str(&state.body).expect("the state is JSON");
    assert_eq!(
        state["buttons"], false,
        "a simulated worker's page only watches"
    );
    let bearer = format!("Bearer {token}");
    assert_eq!(
        http(
            "GET",
            &format!("{base}state"),
            None,
            &[("Authorization", &bearer)]
        )
        .0,
        200
    );
    // No API URL carries the token, right or not.
    for path in ["/state", "/events", "/api/done"] {
        let reply = get(&format!("{path}?token={token}"), "");
        assert_eq!(reply.status, 403, "{path}");
        assert!(reply.body.contains("never in an API URL"), "{}", reply.body);
    }
    // The event stream opens with the cookie.
    let mut events = TcpStream::connect(&host).expect("connect");
    write!(
        events,
        "GET /events HTTP/1.1\r\nHost: {host}\r\n{with_cookie}\r\n"
    )
    .expect("send");
    events
        .set_read_timeout(Some(Duration::from_secs(30)))
        .expect("timeout");
    let mut first = Vec::new();
    let mut byte = [0u8; 1];
    while !first.ends_with(b"\n\n") || !String::from_utf8_lossy(&first).contains("data:") {
        events.read_exact(&mut byte).expect("the stream");
        first.push(byte[0]);
    }
    let first = String::from_utf8_lossy(&first);
    assert!(first.starts_with("HTTP/1.1 200"), "{first}");
    assert!(first.contains("text/event-stream"), "{first}");
    // A press with the cookie, from the page's origin, reaches the episode's verdict: this
    // worker is simulated.
    let body = r#"{"task": "t01"}"#;
    let press = raw(
        &host,
        &format!(
            "POST /api/done HTTP/1.1\r\nHost: {host}\r\nOrigin: http://{host}\r\n{with_cookie}Content-Length: {}\r\n\r\n{body}",
            body.len()
        ),
    );
    assert_eq!(press.status, 409, "{}", press.body);
}

/// Five hundred connections at once, half of them sending their head a byte at a time, hold
/// no thread each: the console's thread count stays where it was, the page is still served
/// to a normal client, the episode goes on, and a head too slow is cut off with 408.
#[test]
fn a_flood_of_connections_neither_stops_the_page_nor_the_episode() {
    let episode = Episode::start(&[
        "--console",
        "127.0.0.1:0",
        "--console-hold",
        "0",
        "--speed",
        "2",
        "--max-time",
        "60",
        "--no-journal",
    ]);
    let url = episode.url.clone();
    let host = authority(&url);
    let before = first_state(&format!("{url}state"));
    let threads = || -> usize {
        let status = std::fs::read_to_string(format!("/proc/{}/status", episode.child.id()))
            .expect("/proc/PID/status");
        status
            .lines()
            .find_map(|l| l.strip_prefix("Threads:"))
            .and_then(|n| n.trim().parse().ok())
            .expect("a thread count")
    };
    let threads_before = threads();

    // 500 connections from 10 threads at once.
    let openers: Vec<_> = (0..10)
        .map(|_| {
            let host = host.clone();
            std::thread::spawn(move || {
                let addr = host.parse().expect("an address");
                (0..50)
                    .filter_map(|_| TcpStream::connect_timeout(&addr, Duration::from_secs(10)).ok())
                    .collect::<Vec<_>>()
            })
        })
        .collect();
    let mut flood: Vec<TcpStream> = openers
        .into_iter()
        .flat_map(|o| o.join().expect("an opener"))
        .collect();
    assert!(
        flood.len() >= 450,
        "only {} connections opened",
        flood.len()
    );
    // Half start a head and never finish it (slowloris); the rest send nothing.
    for stream in flood.iter_mut().step_by(2) {
        let _ = stream.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n");
    }
    // And one more, newest of all, that trickles a header for longer than a request may take.
    let mut slow = TcpStream::connect(&host).expect("connect");
    slow.write_all(b"GET / HTTP/1.1\r\n").expect("send");

    // Meanwhile a normal client gets the page and the state, and the episode goes on.
    for _ in 0..5 {
        let (status, page) = http("GET", &url, None, &[]);
        assert_eq!(status, 200);
        assert!(page.as_str().is_some_and(|p| p.contains("id=\"gantt\"")));
        for stream in flood.iter_mut().step_by(2) {
            let _ = stream.write_all(b"X");
        }
        let _ = slow.write_all(b"X");
        std::thread::sleep(Duration::from_millis(100));
    }
    let threads_during = threads();
    eprintln!(
        "console threads: {threads_before} before the flood, {threads_during} during it ({} connections)",
        flood.len()
    );
    assert!(
        threads_during <= threads_before + 4,
        "{threads_during} threads during the flood, {threads_before} before"
    );
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let (status, state) = http("GET", &format!("{url}state"), None, &[]);
        assert_eq!(status, 200, "{state}");
        if state["time"].as_f64() > before["time"].as_f64() {
            break;
        }
        assert!(Instant::now() < deadline, "the episode stopped: {state}");
        std::thread::sleep(Duration::from_millis(100));
    }
    drop(flood);

    // The trickling head is cut off once its time is up, with a reason.
    let mut trickle = slow.try_clone().expect("clone");
    let writer = std::thread::spawn(move || {
        // Until the console closes the connection.
        while trickle.write_all(b"X").is_ok() {
            std::thread::sleep(Duration::from_millis(200));
        }
    });
    let reply = read_reply(&mut slow);
    assert_eq!(reply.status, 408, "{}", reply.body);
    let _ = slow.shutdown(std::net::Shutdown::Both);
    writer.join().expect("the writer");
}

/// The live cell's stop reaches the page: the stand-in arm loses its link, the arm stops and
/// the console says why.
#[test]
fn the_console_shows_why_the_arm_stopped() {
    let episode = Episode::start(&[
        "--arm",
        "ideal:fail-at=2",
        "--console",
        "127.0.0.1:0",
        "--speed",
        "4",
        "--console-hold",
        "5",
        "--no-journal",
    ]);
    let url = episode.url.clone();
    let deadline = Instant::now() + Duration::from_secs(30);
    let state = loop {
        let (status, state) = http("GET", &format!("{url}state"), None, &[]);
        if status == 200 && state["state"] == "stopped" {
            break state;
        }
        assert!(
            Instant::now() < deadline,
            "the page never showed the stop: {state}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let message = state["message"].as_str().unwrap_or_default();
    assert!(
        message.contains("the arm stopped: communication lost"),
        "{message}"
    );
    let (status, report) = episode.finish();
    assert_eq!(status.code(), Some(1), "{report}");
    assert!(
        report["stopped"]
            .as_str()
            .is_some_and(|s| s.contains("communication lost")),
        "{report}"
    );
}

/// A WebDriver session with chromedriver.
struct Browser {
    driver: Child,
    base: String,
    session: String,
}

impl Browser {
    fn start() -> Browser {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let driver = Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let base = format!("http://127.0.0.1:{port}");
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let ready = agent()
                .get(format!("{base}/status"))
                .call()
                .ok()
                .and_then(|mut r| r.body_mut().read_to_string().ok())
                .and_then(|t| serde_json::from_str::<Value>(&t).ok())
                .is_some_and(|v| v["value"]["ready"] == true);
            if ready {
                break;
            }
            assert!(Instant::now() < deadline, "chromedriver did not get ready");
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("chromium-{port}"));
        let capabilities = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": CHROMIUM,
                // A tablet-sized window; no network beyond loopback is reachable here, so
                // Chromium's background traffic is switched off.
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                         "--no-first-run", "--disable-background-networking",
                         "--disable-component-update", "--disable-sync",
                         "--disable-dev-shm-usage", "--window-size=1024,768",
                         format!("--user-data-dir={}", profile.display())]
            }
        }}});
        let (status, reply) = http(
            "POST",
            &format!("{base}/session"),
            Some(&capabilities.to_string()),
            &[],
        );
        assert_eq!(status, 200, "a WebDriver session: {reply}");
        let session = reply["value"]["sessionId"]
            .as_str()
            .expect("a session id")
            .to_string();
        Browser {
            driver,
            base,
            session,
        }
    }

    fn call(&self, method: &str, path: &str, body: Value) -> Value {
        let url = format!("{}/session/{}{path}", self.base, self.session);
        let (status, reply) = http(method, &url, Some(&body.to_string()), &[]);
        assert_eq!(status, 200, "{method} {path}: {reply}");
        reply["value"].clone()
    }

    fn go(&self, url: &str) {
        self.call("POST", "/url", json!({ "url": url }));
    }

    fn script(&self, script: &str) -> Value {
        self.call(
            "POST",
            "/execute/sync",
            json!({ "script": script, "args": [] }),
        )
    }

    /// The first element matching `css`, if any.
    fn find(&self, css: &str) -> Option<String> {
        let url = format!("{}/session/{}/elements", self.base, self.session);
        let body = json!({ "using": "css selector", "value": css }).to_string();
        let (_, reply) = http("POST", &url, Some(&body), &[]);
        reply["value"]
            .as_array()
            .and_then(|a| a.first())
            .and_then(|e| e.as_object())
            .and_then(|e| e.values().next())
            .and_then(Value::as_str)
            .map(str::to_string)
    }

    /// Clicks `element` as a user does; `false` when the page redrew it away meanwhile.
    fn click(&self, element: &str) -> bool {
        let url = format!(
            "{}/session/{}/element/{element}/click",
            self.base, self.session
        );
        http("POST", &url, Some("{}"), &[]).0 == 200
    }

    /// Focuses `element` and types `text` on the keyboard.
    fn type_into(&self, element: &str, text: &str) -> bool {
        let url = format!(
            "{}/session/{}/element/{element}/value",
            self.base, self.session
        );
        let body = json!({ "text": text }).to_string();
        http("POST", &url, Some(&body), &[]).0 == 200
    }

    fn screenshot(&self, path: &Path) {
        let png = self.call("GET", "/screenshot", Value::Null);
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(png.as_str().expect("base64"))
            .expect("a PNG");
        std::fs::write(path, bytes).expect("write the screenshot");
    }

    fn wait_for(&self, what: &str, timeout: Duration, mut ready: impl FnMut(&Browser) -> bool) {
        let deadline = Instant::now() + timeout;
        while !ready(self) {
            assert!(Instant::now() < deadline, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let url = format!("{}/session/{}", self.base, self.session);
        let _ = agent().delete(&url).call();
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The end-to-end bar: play the worker in headless Chromium, reject the first offer
/// and see it go to the robot, then accept and confirm until the wall stands.
#[test]
fn a_worker_plays_the_twin_from_the_console_in_chromium() {
    let required = std::env::var("TANDEM_REQUIRE_BROWSER").is_ok_and(|v| v == "1");
    if !(Path::new(CHROMIUM).exists() && Path::new(CHROMEDRIVER).exists()) {
        assert!(
            !required,
            "TANDEM_REQUIRE_BROWSER=1 but {CHROMIUM} or {CHROMEDRIVER} is missing (apt-get install chromium chromium-driver)"
        );
        eprintln!(
            "skipped: no {CHROMIUM} and {CHROMEDRIVER} (apt-get install chromium chromium-driver)"
        );
        return;
    }
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("target/tmp has a parent")
        .join("console-e2e");
    std::fs::create_dir_all(&out).expect("target/console-e2e");
    let journal = out.join("journal.jsonl");
    // With a token: the page opens from the printed address, which puts the token in a
    // cookie, and the page's event stream and presses then carry that cookie.
    let episode = Episode::start(&[
        "--seed",
        "0",
        "--human",
        "console",
        "--console",
        "127.0.0.1:0",
        "--console-token",
        "e2e-token-0123",
        "--speed",
        "4",
        "--console-hold",
        "5",
        "--max-time",
        "400",
        "--journal",
        journal.to_str().expect("utf-8 path"),
    ]);
    let browser = Browser::start();
    assert!(episode.url.contains("?token="));
    browser.go(&episode.url);
    let address = browser.call("GET", "/url", Value::Null);
    assert!(
        address.as_str().is_some_and(|a| !a.contains("token")),
        "the page's address keeps the token: {address}"
    );
    let state = |b: &Browser| b.script("return document.getElementById('status').dataset.state");
    browser.wait_for("the page to connect", Duration::from_secs(20), |b| {
        state(b) == "running"
    });

    // 1. Reject the first offer; it goes to the robot on the page. The plan may give the
    // worker a task of their own first: confirm it done when it is, so that offers follow.
    let mut reject = None;
    let mut done_first = 0usize;
    browser.wait_for("an offer", Duration::from_secs(60), |b| {
        if let Some(done) = b.find("button[data-action=done][data-ready=true]")
            && b.click(&done)
        {
            done_first += 1;
            // The press must land before the button is looked for again.
            std::thread::sleep(Duration::from_millis(300));
        }
        reject = b.find("button[data-action=reject]");
        reject.is_some()
    });
    let rejected = browser
        .script("return document.querySelector('button[data-action=reject]').dataset.task")
        .as_str()
        .expect("the offer names its task")
        .to_string();
    assert!(
        browser.click(&reject.expect("found")),
        "the reject button clicks"
    );
    let on_robot = format!(
        "const bar = document.querySelector('rect[data-lane=plan][data-task={rejected}]'); \
         const log = document.getElementById('log').textContent; \
         return !!bar && bar.dataset.agent === 'robot' && log.includes('human rejects {rejected}');"
    );
    browser.wait_for(
        "the rejected task in the robot's plan lane and the log",
        Duration::from_secs(10),
        |b| b.script(&on_robot) == true,
    );
    browser.screenshot(&out.join("rejected.png"));

    // 2. Accept every further offer (the first by keyboard) and confirm every task done.
    let (mut accepted, mut confirmed, mut by_keyboard) = (0usize, done_first, 0usize);
    let started = Instant::now();
    while state(&browser) != "done" {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the job did not finish"
        );
        assert_ne!(state(&browser), "stopped", "the episode stopped");
        if let Some(button) = browser.find("button[data-action=accept]") {
            let task = browser
                .script("return document.querySelector('button[data-action=accept]').dataset.task");
            // The first answer by keyboard: focus the button, press A.
            let pressed = if by_keyboard == 0 {
                let typed = browser.type_into(&button, "a");
                by_keyboard += usize::from(typed);
                typed
            } else {
                let clicked = browser.click(&button);
                accepted += usize::from(clicked);
                clicked
            };
            if !pressed {
                // The page redrew the button away meanwhile; look again.
                continue;
            }
            let gone = format!(
                "return !document.querySelector('#accept-{}')",
                task.as_str().unwrap_or("")
            );
            browser.wait_for("the offer to go", Duration::from_secs(5), |b| {
                b.script(&gone) == true
            });
        }
        if let Some(button) = browser.find("button[data-action=done][data-ready=true]") {
            let task = browser.script(
                "return document.querySelector('button[data-action=done][data-ready=true]').dataset.task",
            );
            if browser.click(&button) {
                confirmed += 1;
                let gone = format!(
                    "return !document.querySelector('button[data-ready=true][data-task={}]')",
                    task.as_str().unwrap_or("")
                );
                browser.wait_for("the task to be done", Duration::from_secs(5), |b| {
                    b.script(&gone) == true
                });
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    // The whole page, still at a tablet's width.
    browser.call(
        "POST",
        "/window/rect",
        json!({"width": 1024, "height": 1500}),
    );
    browser.screenshot(&out.join("console.png"));
    let last = browser.script("return window.tandemConsole.last");
    let task = last["tasks"]
        .as_array()
        .and_then(|t| t.iter().find(|t| t["id"] == rejected.as_str()))
        .expect("the rejected task on the page")
        .clone();
    assert_eq!(task["agent"], "robot", "{task}");
    assert_eq!(task["status"], "done");
    let latencies: Vec<f64> = browser
        .script("return window.tandemConsole.latencies")
        .as_array()
        .expect("latencies")
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    assert!(latencies.len() >= 10, "too few changes seen: {latencies:?}");
    let n = latencies.len();
    let max = latencies.iter().cloned().fold(f64::MIN, f64::max);
    let med = median(latencies.clone());
    eprintln!(
        "console latency, executive change to browser: median {med:.1} ms, max {max:.1} ms over {n} changes; \
         accepted {accepted} by click and {by_keyboard} by key, confirmed {confirmed} done"
    );
    std::fs::write(
        out.join("latency.json"),
        json!({ "median_ms": med, "max_ms": max, "changes": n, "latencies_ms": latencies })
            .to_string(),
    )
    .expect("write latency.json");
    drop(browser);

    let (status, report) = episode.finish();
    assert!(status.success(), "tandem failed: {report}");
    assert_eq!(report["tasks_done"], report["tasks_total"], "{report}");

    // The executive saw it the same way: the rejection, then the robot's assignment, and one
    // completion by the human per confirmation.
    let lines = journal_lines(&journal);
    let updates: Vec<&Value> = lines.iter().filter_map(|l| l.get("update")).collect();
    let position = |pred: &dyn Fn(&Value) -> bool, field: &str| {
        updates.iter().position(|u| {
            u[field]
                .as_array()
                .is_some_and(|items| items.iter().any(pred))
        })
    };
    let rejected_at = position(
        &|e| e["event"] == "rejected" && e["task"] == rejected.as_str() && e["agent"] == "human",
        "events",
    )
    .expect("the journal has the rejection");
    let assigned_at = position(
        &|c| c["command"] == "assign" && c["task"] == rejected.as_str() && c["agent"] == "robot",
        "commands",
    )
    .expect("the journal has the robot's assignment");
    assert!(rejected_at < assigned_at);
    let human_done = updates
        .iter()
        .flat_map(|u| u["events"].as_array().cloned().unwrap_or_default())
        .filter(|e| e["event"] == "completed" && e["agent"] == "human")
        .count();
    assert_eq!(human_done, confirmed);
    assert_eq!(report["tasks_by_agent"]["human"], confirmed);

    // And the journal replays to the same commands.
    let replay = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["replay", journal.to_str().expect("utf-8 path")])
        .output()
        .expect("tandem replay runs");
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
}
