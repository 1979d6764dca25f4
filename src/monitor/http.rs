//! The HTTP side of the monitor: parses one request (httparse; the connections are
//! `conns.rs`'s), checks `Host` and `Origin`, and answers with the page's files, the
//! status, a control message's result, or the WebSocket upgrade (a page keeps its own
//! thread, at most `max_pages` of them).

use super::assets;
use super::conns::Service;
use super::hub::{Hub, PageQueues};
use super::message::MAX_CONTROL_BYTES;
use crate::settings::echo_text as shorten;
use std::io::Write;
use std::net::{IpAddr, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::Duration;

/// A page's kernel send buffer, bytes (Linux doubles it): about half a second of six
/// bodies at 30 Hz, so that a page that stops reading soon skips frames.
const PAGE_SEND_BUFFER: usize = 32 * 1024;
/// The longest request head taken, bytes.
const MAX_HEAD_BYTES: usize = 16 * 1024;
/// How long a write to a page may block (its `101` head and hello).
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);

/// One HTTP request, as far as the monitor reads it.
#[derive(Debug, Default, PartialEq)]
pub(crate) struct Request {
    pub method: String,
    /// The path without the query.
    pub path: String,
    /// Headers, names in lower case.
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Request {
    /// The first header `name` (lower case).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }
}

/// Why a request could not be read: the status to answer with and a message.
#[derive(Debug, PartialEq)]
pub(crate) struct BadRequest(pub u16, pub String);

/// The longest request taken, head and body, bytes.
pub(crate) const MAX_REQUEST_BYTES: usize = MAX_HEAD_BYTES + MAX_CONTROL_BYTES;

/// What a complete request gets.
pub(crate) enum Routed<U> {
    /// These bytes, then the connection is closed.
    Answer(Vec<u8>),
    /// The connection is taken over (the monitor: a WebSocket, with the page's queues
    /// and the `101` head to send before its frames).
    Upgrade(U),
}

/// The monitor on the shared connections: its routes, its pages, its counters.
impl Service for Hub {
    type Upgrade = (PageQueues, String);

    fn route(&self, request: &Request) -> Routed<Self::Upgrade> {
        route(request, self)
    }

    fn hand_over(
        self: &Arc<Self>,
        stream: TcpStream,
        (queues, head): Self::Upgrade,
        stop: &Arc<AtomicBool>,
    ) {
        hand_to_page(stream, head, queues, self.clone(), stop.clone());
    }

    fn timed_out(&self) {
        self.counters.timed_out.fetch_add(1, Relaxed);
    }

    fn evicted(&self) {
        self.counters.evicted.fetch_add(1, Relaxed);
    }

    fn warn(&self, message: std::fmt::Arguments<'_>) {
        Hub::warn(self, message);
    }
}

/// The answer to one complete request (see the module docs for the routes).
pub(crate) fn route(request: &Request, hub: &Hub) -> Routed<(PageQueues, String)> {
    let answer = |out| Routed::Answer(out);
    if request.headers.iter().filter(|(n, _)| n == "host").count() > 1 {
        return answer(response_text(400, "more than one Host header"));
    }
    let host = request.header("host").unwrap_or("");
    if !host_allowed(host, hub.port) {
        hub.counters.refused.fetch_add(1, Relaxed);
        let why = format!(
            "Host {:?} refused: open the monitor by IP address or localhost with port {}",
            shorten(host),
            hub.port
        );
        return answer(response_text(403, &why));
    }
    let file = |kind, text: &str| answer(response(200, kind, text.as_bytes()));
    match (request.method.as_str(), request.path.as_str()) {
        ("GET", "/") | ("GET", "/index.html") => file(assets::HTML_TYPE, assets::INDEX_HTML),
        ("GET", "/app.js") => file(assets::JS_TYPE, assets::APP_JS),
        ("GET", "/style.css") => file(assets::CSS_TYPE, assets::STYLE_CSS),
        ("GET", "/favicon.ico") => answer(response(200, assets::ICON_TYPE, assets::FAVICON_ICO)),
        ("GET", "/status.json") => file("application/json", hub.status().as_str()),
        ("GET", "/ws") => upgrade(request, hub),
        ("POST", "/control") => answer(control(request, hub)),
        (
            _,
            "/" | "/index.html" | "/app.js" | "/style.css" | "/favicon.ico" | "/status.json"
            | "/ws" | "/control",
        ) => answer(response_text(405, "method not allowed")),
        _ => answer(response_text(404, "not found")),
    }
}

/// The request in `buf` once it is all there (its head of at most [`MAX_HEAD_BYTES`],
/// then a body of at most [`MAX_CONTROL_BYTES`] by its `Content-Length`; no chunked
/// bodies), `None` while more is to come.
pub(crate) fn parse_request(buf: &[u8]) -> Result<Option<Request>, BadRequest> {
    let Some((mut request, head_len)) = parse_head(buf)? else {
        if buf.len() > MAX_HEAD_BYTES {
            return Err(BadRequest(
                431,
                format!("request head over {MAX_HEAD_BYTES} bytes"),
            ));
        }
        return Ok(None);
    };
    if request.header("transfer-encoding").is_some() {
        return Err(BadRequest(
            411,
            "send a Content-Length, not a chunked body".into(),
        ));
    }
    let length = content_length(&request)?;
    if length > MAX_CONTROL_BYTES {
        return Err(BadRequest(
            413,
            format!("a body of {length} bytes; at most {MAX_CONTROL_BYTES} are taken"),
        ));
    }
    if buf.len() < head_len + length {
        return Ok(None);
    }
    request.body = buf[head_len..head_len + length].to_vec();
    Ok(Some(request))
}

/// The body's length: every `Content-Length` value (headers and comma-separated lists)
/// must be digits and all the same (RFC 9112 §6.3: else the framing is invalid, 400).
fn content_length(request: &Request) -> Result<usize, BadRequest> {
    let mut length: Option<usize> = None;
    let values = request
        .headers
        .iter()
        .filter(|(n, _)| n == "content-length")
        .flat_map(|(_, v)| v.split(','));
    for v in values {
        let v = v.trim();
        let n = (!v.is_empty() && v.len() <= 19 && v.bytes().all(|b| b.is_ascii_digit()))
            .then(|| v.parse::<usize>().ok())
            .flatten()
            .ok_or_else(|| {
                BadRequest(
                    400,
                    format!("Content-Length {:?} is not a number of bytes", shorten(v)),
                )
            })?;
        match length {
            Some(l) if l != n => {
                return Err(BadRequest(
                    400,
                    format!("conflicting Content-Length values {l} and {n}; send one"),
                ));
            }
            _ => length = Some(n),
        }
    }
    Ok(length.unwrap_or(0))
}

/// The request head in `buf`, with its length, or `None` when it is not complete yet.
fn parse_head(buf: &[u8]) -> Result<Option<(Request, usize)>, BadRequest> {
    let mut headers = [httparse::EMPTY_HEADER; 48];
    let mut parsed = httparse::Request::new(&mut headers);
    let len = match parsed.parse(buf) {
        Ok(httparse::Status::Complete(len)) => len,
        Ok(httparse::Status::Partial) => return Ok(None),
        Err(e) => return Err(BadRequest(400, format!("not an HTTP request: {e}"))),
    };
    let path = parsed.path.unwrap_or("/");
    let request = Request {
        method: parsed.method.unwrap_or("").to_string(),
        path: path.split(['?', '#']).next().unwrap_or("/").to_string(),
        headers: parsed
            .headers
            .iter()
            .map(|h| {
                (
                    h.name.to_ascii_lowercase(),
                    String::from_utf8_lossy(h.value).trim().to_string(),
                )
            })
            .collect(),
        body: Vec::new(),
    };
    Ok(Some((request, len)))
}

/// Whether a `Host` header names this server in a way no other site can: an IP address
/// or `localhost`, with the server's `port` (or no port when it is 80). A DNS-rebinding
/// page reaches the server under its own domain name, which this refuses.
pub(crate) fn host_allowed(host: &str, port: u16) -> bool {
    let (name, host_port) = if let Some(rest) = host.strip_prefix('[') {
        let Some((ip, after)) = rest.split_once(']') else {
            return false;
        };
        if ip.parse::<std::net::Ipv6Addr>().is_err() {
            return false;
        }
        (ip, after.strip_prefix(':'))
    } else {
        match host.rsplit_once(':') {
            Some((name, p)) => (name, Some(p)),
            None => (host, None),
        }
    };
    let port_ok = match host_port {
        Some(p) => p.parse::<u16>() == Ok(port),
        None => port == 80,
    };
    let name_ok = name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok();
    port_ok && name_ok && !name.is_empty()
}

/// Whether a request comes from the page's own origin: its `Origin` is `http://` and the
/// `Host` it was sent to (which [`host_allowed`] checked).
pub(crate) fn same_origin(request: &Request) -> bool {
    match (request.header("origin"), request.header("host")) {
        (Some(origin), Some(host)) => origin
            .strip_prefix("http://")
            .is_some_and(|o| o.eq_ignore_ascii_case(host)),
        _ => false,
    }
}

/// `POST /control`: one control message from the page's own origin.
fn control(request: &Request, hub: &Hub) -> Vec<u8> {
    if !same_origin(request) {
        return refuse_origin(request, hub);
    }
    let (status, body) = match hub.control(&request.body) {
        Ok(command) => (200, serde_json::json!({"ok": true, "command": command})),
        Err(error) => (400, serde_json::json!({"ok": false, "error": error})),
    };
    response(status, "application/json", body.to_string().as_bytes())
}

fn refuse_origin(request: &Request, hub: &Hub) -> Vec<u8> {
    hub.counters.refused.fetch_add(1, Relaxed);
    let origin = shorten(request.header("origin").unwrap_or("none"));
    hub.warn(format_args!(
        "monitor: refused {} {} from origin {origin:?} (only the page itself may steer the stream)",
        shorten(&request.method),
        shorten(&request.path)
    ));
    response_text(
        403,
        &format!("origin {origin:?} refused: only the monitor page itself may do this"),
    )
}

/// `GET /ws`: checks the origin and the upgrade headers and takes a page's place; the
/// `101` head is sent by the page's thread ([`hand_to_page`]).
fn upgrade(request: &Request, hub: &Hub) -> Routed<(PageQueues, String)> {
    if !same_origin(request) {
        return Routed::Answer(refuse_origin(request, hub));
    }
    let has_token = |name: &str, token: &str| {
        request
            .header(name)
            .is_some_and(|v| v.split(',').any(|t| t.trim().eq_ignore_ascii_case(token)))
    };
    let key = request.header("sec-websocket-key");
    let (true, true, Some("13"), Some(key)) = (
        has_token("upgrade", "websocket"),
        has_token("connection", "upgrade"),
        request.header("sec-websocket-version"),
        key,
    ) else {
        return Routed::Answer(response_text(
            400,
            "expected a WebSocket upgrade (Upgrade: websocket, Sec-WebSocket-Version: 13)",
        ));
    };
    let Some(queues) = hub.open_page() else {
        hub.counters.refused.fetch_add(1, Relaxed);
        return Routed::Answer(response_text(
            503,
            &format!(
                "{} pages are open already (monitor.max_pages)",
                hub.max_pages
            ),
        ));
    };
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    let head = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
    );
    Routed::Upgrade((queues, head))
}

/// Gives an upgraded connection its own thread: the `101` head, then the page's loop
/// ([`super::page::run`]), its kernel send buffer kept at [`PAGE_SEND_BUFFER`] so that
/// a page that falls behind skips frames instead of seeing old ones.
pub(crate) fn hand_to_page(
    mut stream: TcpStream,
    head: String,
    queues: PageQueues,
    hub: Arc<Hub>,
    stop: Arc<AtomicBool>,
) {
    let id = queues.id;
    let page_hub = hub.clone();
    let spawned = std::thread::Builder::new()
        .name("moodcast-monitor-page".into())
        .spawn(move || {
            let _ = socket2::SockRef::from(&stream).set_send_buffer_size(PAGE_SEND_BUFFER);
            if stream.set_nonblocking(false).is_ok()
                && stream.set_write_timeout(Some(WRITE_TIMEOUT)).is_ok()
                && stream.write_all(head.as_bytes()).is_ok()
            {
                super::page::run(stream, &queues, &page_hub, &stop);
            }
            page_hub.close_page(queues.id);
        });
    if spawned.is_err() {
        hub.close_page(id);
    }
}

/// A plain-text response.
pub(crate) fn response_text(status: u16, text: &str) -> Vec<u8> {
    response(status, "text/plain; charset=utf-8", text.as_bytes())
}

/// A whole response, to be sent before the connection is closed.
pub(crate) fn response(status: u16, content_type: &str, body: &[u8]) -> Vec<u8> {
    let reason = match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        411 => "Length Required",
        413 => "Content Too Large",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        _ => "",
    };
    let mut out = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nConnection: close\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nX-Frame-Options: DENY\r\nContent-Security-Policy: {}\r\n\r\n",
        body.len(),
        assets::CSP,
    )
    .into_bytes();
    out.extend_from_slice(body);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_ip_addresses_and_localhost_with_our_port_are_hosts() {
        for ok in [
            "127.0.0.1:8090",
            "localhost:8090",
            "LOCALHOST:8090",
            "[::1]:8090",
            "192.168.1.20:8090",
        ] {
            assert!(host_allowed(ok, 8090), "{ok}");
        }
        for bad in [
            "evil.example:8090",
            "127.0.0.1:8091",
            "127.0.0.1",
            "",
            ":8090",
            "[::1]",
            "[evil]:8090",
            "127.0.0.1:8090:1",
        ] {
            assert!(!host_allowed(bad, 8090), "{bad}");
        }
        assert!(host_allowed("127.0.0.1", 80));
    }

    fn request(headers: &[(&str, &str)]) -> Request {
        Request {
            method: "GET".into(),
            path: "/ws".into(),
            headers: headers
                .iter()
                .map(|(n, v)| (n.to_string(), v.to_string()))
                .collect(),
            body: Vec::new(),
        }
    }

    #[test]
    fn the_origin_must_be_the_page_itself() {
        let host = ("host", "127.0.0.1:8090");
        assert!(same_origin(&request(&[
            host,
            ("origin", "http://127.0.0.1:8090")
        ])));
        assert!(!same_origin(&request(&[
            host,
            ("origin", "http://evil.example")
        ])));
        assert!(!same_origin(&request(&[
            host,
            ("origin", "https://127.0.0.1:8090")
        ])));
        assert!(!same_origin(&request(&[
            host,
            ("origin", "http://localhost:8090")
        ])));
        assert!(!same_origin(&request(&[host, ("origin", "null")])));
        assert!(!same_origin(&request(&[host])));
    }

    #[test]
    fn requests_are_read_with_limits() {
        let raw =
            b"POST /control?x=1 HTTP/1.1\r\nHost: 127.0.0.1:1\r\nContent-Length: 5\r\n\r\nhello";
        let r = parse_request(raw).unwrap().unwrap();
        assert_eq!((r.method.as_str(), r.path.as_str()), ("POST", "/control"));
        assert_eq!(r.header("host"), Some("127.0.0.1:1"));
        assert_eq!(r.body, b"hello");
        let big = format!(
            "POST / HTTP/1.1\r\nContent-Length: {}\r\n\r\n",
            MAX_CONTROL_BYTES + 1
        );
        assert_eq!(parse_request(big.as_bytes()).unwrap_err().0, 413);
        assert_eq!(
            parse_request(b"\x00\x01garbage\r\n\r\n").unwrap_err().0,
            400
        );
        let long = format!("GET / HTTP/1.1\r\nX: {}\r\n", "a".repeat(MAX_HEAD_BYTES));
        assert_eq!(parse_request(long.as_bytes()).unwrap_err().0, 431);
        assert_eq!(
            parse_request(b"GET / HTTP/1.1\r\n"),
            Ok(None),
            "not complete yet"
        );
        let partial = b"POST / HTTP/1.1\r\nContent-Length: 5\r\n\r\nhel";
        assert_eq!(parse_request(partial), Ok(None), "the body is still coming");
    }

    #[test]
    fn conflicting_content_lengths_are_refused() {
        let with = |lengths: &[&str]| {
            let mut raw = String::from("POST /control HTTP/1.1\r\n");
            for l in lengths {
                raw.push_str(&format!("Content-Length: {l}\r\n"));
            }
            raw.push_str("\r\n{\"emotion\":\"sad\"}");
            parse_request(raw.as_bytes()).map(|r| r.map(|r| r.body.len()))
        };
        assert_eq!(with(&["17", "0"]).unwrap_err().0, 400);
        assert_eq!(with(&["17, 0"]).unwrap_err().0, 400);
        assert_eq!(with(&["+17"]).unwrap_err().0, 400);
        assert_eq!(with(&["-1"]).unwrap_err().0, 400);
        assert!(with(&["1".repeat(300).as_str()]).unwrap_err().1.len() < 200);
        assert_eq!(
            with(&["17", "17"]),
            Ok(Some(17)),
            "the same value twice is one length"
        );
        assert_eq!(with(&["17"]), Ok(Some(17)));
    }
}
