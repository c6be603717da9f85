//! The little HTTP/1.1 the console speaks, as pure functions: a request head read from bytes,
//! the gate every request passes before any work is done for it (size, token, origin, body
//! length), and responses as bytes. No sockets here; [`super::server`] does the I/O.
//!
//! Every connection carries one request and is closed after its response (`Connection:
//! close`), so there is no keep-alive state, no pipelining and no chunked bodies.

use std::net::SocketAddr;

/// The largest request head taken (request line and headers): a browser's is under 2 KiB.
pub const MAX_HEAD: usize = 8 * 1024;

/// A request line and its headers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Head {
    pub method: String,
    /// The path without the query.
    pub path: String,
    pub query: Option<String>,
    pub headers: Vec<(String, String)>,
}

impl Head {
    /// The first header named `name` (case-insensitive).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    fn all<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.headers
            .iter()
            .filter(move |(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    /// The query's `token`, if it has one.
    pub fn query_token(&self) -> Option<&str> {
        self.query.as_deref()?.split('&').find_map(|kv| {
            let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
            (k == "token").then_some(v)
        })
    }
}

/// What a read buffer holds so far.
#[derive(Debug, PartialEq, Eq)]
pub enum Parsed {
    /// The head is not complete yet.
    Partial,
    /// The head, and where the body starts in the buffer.
    Complete(Head, usize),
}

/// A request that is refused before anything is done for it: its status and reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Refused {
    pub status: u16,
    pub reason: String,
}

fn refused(status: u16, reason: impl Into<String>) -> Refused {
    Refused {
        status,
        reason: reason.into(),
    }
}

/// Reads a request head from the start of `buf`. A head larger than [`MAX_HEAD`] is refused
/// (431) as soon as that many bytes came without its end, so a client cannot make the console
/// hold more.
pub fn parse_head(buf: &[u8]) -> Result<Parsed, Refused> {
    let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") else {
        return if buf.len() > MAX_HEAD {
            Err(refused(
                431,
                format!("the request head is over {MAX_HEAD} bytes"),
            ))
        } else {
            Ok(Parsed::Partial)
        };
    };
    if end > MAX_HEAD {
        return Err(refused(
            431,
            format!("the request head is over {MAX_HEAD} bytes"),
        ));
    }
    let bad = |why: &str| refused(400, format!("a malformed request: {why}"));
    let text = std::str::from_utf8(&buf[..end]).map_err(|_| bad("the head is not UTF-8"))?;
    let mut lines = text.split("\r\n");
    let line = lines.next().unwrap_or_default();
    let mut parts = line.split(' ');
    let (Some(method), Some(target), Some(version), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(bad("the request line is not `METHOD /path HTTP/1.1`"));
    };
    if !version.starts_with("HTTP/1.") {
        return Err(refused(505, "only HTTP/1.x is spoken here"));
    }
    if method.is_empty() || !method.bytes().all(|b| b.is_ascii_uppercase()) {
        return Err(bad("the method"));
    }
    if !target.starts_with('/') {
        return Err(bad("the path must start with /"));
    }
    let (path, query) = match target.split_once('?') {
        Some((p, q)) => (p, Some(q.to_string())),
        None => (target, None),
    };
    let mut headers = Vec::new();
    for line in lines {
        let Some((name, value)) = line.split_once(':') else {
            return Err(bad("a header line without `:`"));
        };
        if name.is_empty() || !name.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(bad("a header name"));
        }
        headers.push((name.to_string(), value.trim().to_string()));
    }
    let head = Head {
        method: method.to_string(),
        path: path.to_string(),
        query,
        headers,
    };
    Ok(Parsed::Complete(head, end + 4))
}

/// Compares every byte, so the time taken does not say how much of a guess was right.
fn same_secret(given: &str, expected: &str) -> bool {
    given.len() == expected.len()
        && given
            .bytes()
            .zip(expected.bytes())
            .fold(0u8, |acc, (a, b)| acc | (a ^ b))
            == 0
}

/// The routes, once a request is let in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Route {
    Page,
    State,
    Events,
    /// A press; its body has this many bytes.
    Answer(usize),
    Done(usize),
}

/// What the gate decides.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Admission {
    Route(Route),
    /// The page opened with the token in its URL: set the cookie and go to `/`, so the token
    /// leaves the address bar and lives in the cookie from then on.
    SetCookie,
    Refused(Refused),
}

/// What every request is checked against: the console's token and where it listens.
#[derive(Clone, Debug)]
pub struct Gate {
    pub token: Option<String>,
    pub addr: SocketAddr,
    /// The body limit of a press.
    pub max_body: usize,
}

impl Gate {
    /// The cookie's name carries the port: consoles on two ports of one host must not
    /// overwrite each other's cookie (cookies ignore the port).
    pub fn cookie_name(&self) -> String {
        format!("tandem_console_{}", self.addr.port())
    }

    /// The `Set-Cookie` value: readable by no script (HttpOnly), sent by no other site
    /// (SameSite=Strict), for the whole console.
    pub fn set_cookie(&self) -> Option<String> {
        let token = self.token.as_ref()?;
        Some(format!(
            "{}={token}; Path=/; HttpOnly; SameSite=Strict",
            self.cookie_name()
        ))
    }

    fn cookie<'a>(&self, head: &'a Head) -> Option<&'a str> {
        let name = self.cookie_name();
        head.all("Cookie")
            .flat_map(|c| c.split(';'))
            .filter_map(|kv| kv.trim().split_once('='))
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v)
    }

    /// Whether a `Host` names this console: its port, and for a console bound to one address,
    /// that address (or `localhost` on loopback). A page served under another name (DNS
    /// rebinding) is not this console's page.
    pub fn host_ok(&self, host: &str) -> bool {
        let Some((name, port)) = host.rsplit_once(':') else {
            return false;
        };
        if port.parse::<u16>().ok() != Some(self.addr.port()) {
            return false;
        }
        let ip = self.addr.ip();
        if ip.is_unspecified() {
            return !name.is_empty();
        }
        let literal = match ip {
            std::net::IpAddr::V4(v4) => v4.to_string(),
            std::net::IpAddr::V6(v6) => format!("[{v6}]"),
        };
        name == literal || (ip.is_loopback() && name.eq_ignore_ascii_case("localhost"))
    }

    /// A POST comes from the console's own page: its `Origin` (or, without one, its
    /// `Referer`'s origin) is `http://` and the `Host` it was sent to, and that host is this
    /// console. A browser sends `Origin` on every POST, so a missing one is not a page's press.
    fn same_origin(&self, head: &Head) -> Result<(), Refused> {
        let host = head
            .header("Host")
            .ok_or_else(|| refused(400, "a request without Host"))?;
        let origin = match (head.header("Origin"), head.header("Referer")) {
            (Some(o), _) => o.to_string(),
            (None, Some(r)) => {
                // scheme://authority of the referring page.
                let after = r.split_once("://").map_or("", |(_, rest)| rest);
                let authority = after.split(['/', '?', '#']).next().unwrap_or_default();
                let scheme = r.split_once("://").map_or("", |(s, _)| s);
                format!("{scheme}://{authority}")
            }
            (None, None) => {
                return Err(refused(
                    403,
                    "a press must come from the console's page (no Origin or Referer)",
                ));
            }
        };
        if origin == format!("http://{host}") && self.host_ok(host) {
            Ok(())
        } else {
            Err(refused(
                403,
                format!("a press from another origin ({origin}) is refused"),
            ))
        }
    }

    /// The credential a request carries: `Authorization: Bearer`, or the cookie.
    fn credential<'a>(&self, head: &'a Head) -> Option<&'a str> {
        head.header("Authorization")
            .and_then(|v| v.strip_prefix("Bearer "))
            .or_else(|| self.cookie(head))
    }

    fn authorised(&self, head: &Head) -> Result<(), Refused> {
        let Some(expected) = &self.token else {
            return Ok(());
        };
        match self.credential(head) {
            None => Err(refused(
                401,
                "this console needs its token: open the address it printed at start \
                 (…/?token=…), or send Authorization: Bearer TOKEN",
            )),
            Some(given) if same_secret(given, expected) => Ok(()),
            Some(_) => Err(refused(
                403,
                "wrong console token: open the address this console printed at start",
            )),
        }
    }

    /// Decides a request from its head alone, before its body is read or anything is built
    /// for it.
    pub fn admit(&self, head: &Head) -> Admission {
        match self.decide(head) {
            Ok(a) => a,
            Err(r) => Admission::Refused(r),
        }
    }

    fn decide(&self, head: &Head) -> Result<Admission, Refused> {
        let page = matches!(head.path.as_str(), "/" | "/index.html");
        if let Some(given) = head.query_token() {
            // A token in a URL ends up in histories, logs and Referer headers: only the page
            // takes it, once, to set the cookie.
            if !page {
                return Err(refused(
                    403,
                    "the token goes in the console's cookie or an Authorization header, \
                     never in an API URL",
                ));
            }
            if let Some(expected) = &self.token
                && head.method == "GET"
            {
                return if same_secret(given, expected) {
                    Ok(Admission::SetCookie)
                } else {
                    Err(refused(403, "wrong console token"))
                };
            }
        }
        self.authorised(head)?;
        let method = head.method.as_str();
        let route = match (method, head.path.as_str()) {
            ("GET", "/" | "/index.html") => Route::Page,
            ("GET", "/state") => Route::State,
            ("GET", "/events") => Route::Events,
            ("POST", path @ ("/api/answer" | "/api/done")) => {
                self.same_origin(head)?;
                if head.header("Transfer-Encoding").is_some() {
                    return Err(refused(411, "send the press with a Content-Length"));
                }
                let length = head
                    .header("Content-Length")
                    .ok_or_else(|| refused(411, "send the press with a Content-Length"))?;
                let length: usize = length
                    .parse()
                    .map_err(|_| refused(400, format!("Content-Length `{length}`")))?;
                if length > self.max_body {
                    return Err(refused(
                        413,
                        format!("a press is at most {} bytes", self.max_body),
                    ));
                }
                if path == "/api/answer" {
                    Route::Answer(length)
                } else {
                    Route::Done(length)
                }
            }
            (_, path @ ("/" | "/index.html" | "/state" | "/events")) => {
                return Err(refused(405, format!("{path} takes GET")));
            }
            (_, path @ ("/api/answer" | "/api/done")) => {
                return Err(refused(405, format!("{path} takes POST")));
            }
            (_, path) => return Err(refused(404, format!("no such page: {path}"))),
        };
        Ok(Admission::Route(route))
    }
}

fn reason_phrase(status: u16) -> &'static str {
    match status {
        200 => "OK",
        303 => "See Other",
        400 => "Bad Request",
        401 => "Unauthorized",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        409 => "Conflict",
        411 => "Length Required",
        413 => "Content Too Large",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        505 => "HTTP Version Not Supported",
        _ => "",
    }
}

/// A whole response: status line, headers, body.
pub fn response(status: u16, content_type: &str, extra: &[(&str, &str)], body: &[u8]) -> Vec<u8> {
    let mut out = format!(
        "HTTP/1.1 {status} {}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nConnection: close\r\nX-Content-Type-Options: nosniff\r\n",
        reason_phrase(status),
        body.len()
    );
    for (name, value) in extra {
        out.push_str(&format!("{name}: {value}\r\n"));
    }
    out.push_str("\r\n");
    let mut out = out.into_bytes();
    out.extend_from_slice(body);
    out
}

/// A JSON response.
pub fn json(status: u16, body: &serde_json::Value) -> Vec<u8> {
    response(status, "application/json", &[], body.to_string().as_bytes())
}

/// An error with its reason as JSON: `{"error": "..."}`.
pub fn error(status: u16, reason: &str) -> Vec<u8> {
    json(status, &serde_json::json!({ "error": reason }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head(text: &str) -> Head {
        match parse_head(text.as_bytes()) {
            Ok(Parsed::Complete(h, _)) => h,
            other => panic!("{text:?}: {other:?}"),
        }
    }

    fn gate(token: Option<&str>, addr: &str) -> Gate {
        Gate {
            token: token.map(str::to_string),
            addr: addr.parse().expect("an address"),
            max_body: 4096,
        }
    }

    fn status(a: Admission) -> u16 {
        match a {
            Admission::Route(_) => 200,
            Admission::SetCookie => 303,
            Admission::Refused(r) => r.status,
        }
    }

    #[test]
    fn a_head_is_read_whole_or_refused_past_its_limit() {
        assert_eq!(
            parse_head(b"GET / HTTP/1.1\r\nHost: a"),
            Ok(Parsed::Partial)
        );
        let h = head("GET /state?x=1&token=abc HTTP/1.1\r\nHost: a:1\r\nCookie: k=v\r\n\r\n");
        assert_eq!((h.method.as_str(), h.path.as_str()), ("GET", "/state"));
        assert_eq!(h.query_token(), Some("abc"));
        assert_eq!(h.header("host"), Some("a:1"));
        let body_at = match parse_head(b"POST /api/done HTTP/1.1\r\n\r\n{}") {
            Ok(Parsed::Complete(_, at)) => at,
            other => panic!("{other:?}"),
        };
        assert_eq!(body_at, 27);
        let long = format!("GET / HTTP/1.1\r\nX: {}", "a".repeat(MAX_HEAD));
        assert_eq!(parse_head(long.as_bytes()).unwrap_err().status, 431);
        for bad in [
            "GET /\r\n\r\n",
            "GET  / HTTP/1.1\r\n\r\n",
            "get / HTTP/1.1\r\n\r\n",
            "GET http://a/ HTTP/1.1\r\n\r\n",
            "GET / HTTP/1.1\r\nno colon\r\n\r\n",
        ] {
            assert_eq!(
                parse_head(bad.as_bytes()).unwrap_err().status,
                400,
                "{bad:?}"
            );
        }
        assert_eq!(parse_head(b"GET / HTTP/2\r\n\r\n").unwrap_err().status, 505);
    }

    #[test]
    fn the_token_opens_the_page_once_then_lives_in_the_cookie() {
        let g = gate(Some("s3cret-token"), "127.0.0.1:8080");
        let cookie = g.set_cookie().expect("a cookie");
        assert_eq!(
            cookie,
            "tandem_console_8080=s3cret-token; Path=/; HttpOnly; SameSite=Strict"
        );
        let h = |t: &str| head(&format!("{t}\r\nHost: 127.0.0.1:8080\r\n\r\n"));
        assert_eq!(
            g.admit(&h("GET /?token=s3cret-token HTTP/1.1")),
            Admission::SetCookie
        );
        assert_eq!(status(g.admit(&h("GET /?token=wrong-token HTTP/1.1"))), 403);
        assert_eq!(status(g.admit(&h("GET / HTTP/1.1"))), 401);
        // In an API URL the token is refused, right or wrong.
        for path in ["/state", "/events", "/api/done", "/nowhere"] {
            let r = g.admit(&h(&format!("GET {path}?token=s3cret-token HTTP/1.1")));
            assert_eq!(status(r), 403, "{path}");
        }
        let with_cookie = head(
            "GET /events HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n\
             Cookie: other=1; tandem_console_8080=s3cret-token\r\n\r\n",
        );
        assert_eq!(g.admit(&with_cookie), Admission::Route(Route::Events));
        // Another port's cookie is another console's.
        let other_port = head(
            "GET /state HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n\
             Cookie: tandem_console_8081=s3cret-token\r\n\r\n",
        );
        assert_eq!(status(g.admit(&other_port)), 401);
        let bearer = head("GET /state HTTP/1.1\r\nAuthorization: Bearer s3cret-token\r\n\r\n");
        assert_eq!(g.admit(&bearer), Admission::Route(Route::State));
        // Without a token (loopback) everything is open, and a query token is only ignored
        // on the page.
        let open = gate(None, "127.0.0.1:8080");
        assert_eq!(
            open.admit(&h("GET / HTTP/1.1")),
            Admission::Route(Route::Page)
        );
        assert_eq!(
            open.admit(&h("GET /?token=x HTTP/1.1")),
            Admission::Route(Route::Page)
        );
        assert_eq!(status(open.admit(&h("GET /state?token=x HTTP/1.1"))), 403);
    }

    #[test]
    fn a_press_comes_from_the_consoles_own_origin_with_a_small_body() {
        let g = gate(None, "127.0.0.1:8080");
        let post = |extra: &str| {
            g.admit(&head(&format!(
                "POST /api/done HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n{extra}\r\n"
            )))
        };
        assert_eq!(
            post("Origin: http://127.0.0.1:8080\r\nContent-Length: 15\r\n"),
            Admission::Route(Route::Done(15))
        );
        assert_eq!(
            post("Referer: http://127.0.0.1:8080/\r\nContent-Length: 15\r\n"),
            Admission::Route(Route::Done(15))
        );
        for (extra, code) in [
            ("Origin: http://evil.example\r\nContent-Length: 15\r\n", 403),
            (
                "Referer: http://evil.example/x\r\nContent-Length: 15\r\n",
                403,
            ),
            ("Origin: null\r\nContent-Length: 15\r\n", 403),
            (
                "Origin: http://127.0.0.1:8081\r\nContent-Length: 15\r\n",
                403,
            ),
            ("Content-Length: 15\r\n", 403),
            ("Origin: http://127.0.0.1:8080\r\n", 411),
            (
                "Origin: http://127.0.0.1:8080\r\nContent-Length: 10485760\r\n",
                413,
            ),
            (
                "Origin: http://127.0.0.1:8080\r\nContent-Length: -1\r\n",
                400,
            ),
        ] {
            assert_eq!(status(post(extra)), code, "{extra:?}");
        }
        // A page served under another name (DNS rebinding to loopback) is not ours.
        let rebound = head(
            "POST /api/done HTTP/1.1\r\nHost: evil.example:8080\r\n\
             Origin: http://evil.example:8080\r\nContent-Length: 15\r\n\r\n",
        );
        assert_eq!(status(g.admit(&rebound)), 403);
        let localhost = head(
            "POST /api/answer HTTP/1.1\r\nHost: localhost:8080\r\n\
             Origin: http://localhost:8080\r\nContent-Length: 30\r\n\r\n",
        );
        assert_eq!(g.admit(&localhost), Admission::Route(Route::Answer(30)));
        // Bound to every address, the page's own host is whatever the browser asked for.
        let lan = gate(Some("s3cret-token"), "0.0.0.0:8080");
        let tablet = head(
            "POST /api/done HTTP/1.1\r\nHost: 192.168.1.20:8080\r\n\
             Origin: http://192.168.1.20:8080\r\nCookie: tandem_console_8080=s3cret-token\r\n\
             Content-Length: 15\r\n\r\n",
        );
        assert_eq!(lan.admit(&tablet), Admission::Route(Route::Done(15)));
    }
}
