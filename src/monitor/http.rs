//! The HTTP side of the monitor: accepts connections, reads one request each (httparse),
//! checks `Host` and `Origin`, and serves the page's files, the status, control
//! messages, or the WebSocket upgrade. One short-lived thread per connection (a page's
//! WebSocket keeps its thread), bounded by `max_pages` plus a few.

use super::assets;
use super::hub::Hub;
use super::message::MAX_CONTROL_BYTES;
use std::io::{Read, Write};
use std::net::{IpAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::time::Duration;

/// Connections served at once besides the pages (page loads, POSTs).
const EXTRA_CONNECTIONS: usize = 16;
/// A page's kernel send buffer, bytes (Linux doubles it): about half a second of six
/// bodies at 30 Hz, so that a page that stops reading soon skips frames.
const PAGE_SEND_BUFFER: usize = 32 * 1024;
/// The longest request head taken, bytes.
const MAX_HEAD_BYTES: usize = 16 * 1024;
/// How long a client may take to send its request.
const READ_TIMEOUT: Duration = Duration::from_secs(5);
/// How long a response may take to leave.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);

/// One HTTP request, as far as the monitor reads it.
#[derive(Debug, Default)]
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

/// Accepts connections until `stop`, each served on its own thread.
pub(crate) fn serve(listener: TcpListener, hub: Arc<Hub>, stop: Arc<AtomicBool>) {
    let active = Arc::new(AtomicUsize::new(0));
    let limit = hub.max_pages + EXTRA_CONNECTIONS;
    while !stop.load(Relaxed) {
        let mut stream = match listener.accept() {
            Ok((s, _)) => s,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
                continue;
            }
            Err(e) => {
                hub.warn(format_args!("monitor: accept: {e}"));
                std::thread::sleep(Duration::from_millis(20));
                continue;
            }
        };
        if stream.set_nonblocking(false).is_err()
            || stream.set_read_timeout(Some(READ_TIMEOUT)).is_err()
            || stream.set_write_timeout(Some(WRITE_TIMEOUT)).is_err()
        {
            continue;
        }
        if active.load(Relaxed) >= limit {
            hub.counters.refused.fetch_add(1, Relaxed);
            respond_text(&mut stream, 503, "too many connections to the monitor");
            continue;
        }
        active.fetch_add(1, Relaxed);
        let (hub, stop, done) = (hub.clone(), stop.clone(), active.clone());
        let spawned = std::thread::Builder::new()
            .name("moodcast-monitor-page".into())
            .spawn(move || {
                handle(stream, &hub, &stop);
                done.fetch_sub(1, Relaxed);
            });
        if spawned.is_err() {
            active.fetch_sub(1, Relaxed);
        }
    }
}

/// Serves one connection: one request (or a page's WebSocket), then closes it.
fn handle(mut stream: TcpStream, hub: &Hub, stop: &AtomicBool) {
    let request = match read_request(&mut stream) {
        Ok(r) => r,
        Err(BadRequest(status, message)) => {
            respond_text(&mut stream, status, &message);
            return;
        }
    };
    if request.headers.iter().filter(|(n, _)| n == "host").count() > 1 {
        respond_text(&mut stream, 400, "more than one Host header");
        return;
    }
    let host = request.header("host").unwrap_or("");
    if !host_allowed(host, hub.port) {
        hub.counters.refused.fetch_add(1, Relaxed);
        let why = format!(
            "Host {host:?} refused: open the monitor by IP address or localhost with port {}",
            hub.port
        );
        respond_text(&mut stream, 403, &why);
        return;
    }
    match (request.method.as_str(), request.path.as_str()) {
        ("GET", "/") | ("GET", "/index.html") => {
            respond(
                &mut stream,
                200,
                assets::HTML_TYPE,
                assets::INDEX_HTML.as_bytes(),
            );
        }
        ("GET", "/app.js") => respond(&mut stream, 200, assets::JS_TYPE, assets::APP_JS.as_bytes()),
        ("GET", "/style.css") => {
            respond(
                &mut stream,
                200,
                assets::CSS_TYPE,
                assets::STYLE_CSS.as_bytes(),
            );
        }
        ("GET", "/status.json") => {
            let status = hub.status();
            respond(&mut stream, 200, "application/json", status.as_bytes());
        }
        ("GET", "/ws") => upgrade(stream, &request, hub, stop),
        ("POST", "/control") => control(&mut stream, &request, hub),
        (
            _,
            "/" | "/index.html" | "/app.js" | "/style.css" | "/status.json" | "/ws" | "/control",
        ) => {
            respond_text(&mut stream, 405, "method not allowed");
        }
        _ => respond_text(&mut stream, 404, "not found"),
    }
}

/// Reads one request: its head (at most [`MAX_HEAD_BYTES`]) and a body of at most
/// [`MAX_CONTROL_BYTES`] (`Content-Length`; no chunked bodies).
pub(crate) fn read_request(stream: &mut impl Read) -> Result<Request, BadRequest> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    let (mut request, head_len) = loop {
        let n = stream
            .read(&mut chunk)
            .map_err(|e| BadRequest(408, format!("reading the request: {e}")))?;
        if n == 0 {
            return Err(BadRequest(400, "the connection closed mid-request".into()));
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some(parsed) = parse_head(&buf)? {
            break parsed;
        }
        if buf.len() > MAX_HEAD_BYTES {
            return Err(BadRequest(
                431,
                format!("request head over {MAX_HEAD_BYTES} bytes"),
            ));
        }
    };
    let length = match request.header("content-length") {
        None => 0,
        Some(v) => v
            .trim()
            .parse::<usize>()
            .map_err(|_| BadRequest(400, format!("Content-Length {v:?} is not a number")))?,
    };
    if request.header("transfer-encoding").is_some() {
        return Err(BadRequest(
            411,
            "send a Content-Length, not a chunked body".into(),
        ));
    }
    if length > MAX_CONTROL_BYTES {
        return Err(BadRequest(
            413,
            format!("a body of {length} bytes; at most {MAX_CONTROL_BYTES} are taken"),
        ));
    }
    let mut body = buf.split_off(head_len.min(buf.len()));
    while body.len() < length {
        let n = stream
            .read(&mut chunk)
            .map_err(|e| BadRequest(408, format!("reading the body: {e}")))?;
        if n == 0 {
            return Err(BadRequest(400, "the connection closed mid-body".into()));
        }
        body.extend_from_slice(&chunk[..n]);
    }
    body.truncate(length);
    request.body = body;
    Ok(request)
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
fn control(stream: &mut TcpStream, request: &Request, hub: &Hub) {
    if !same_origin(request) {
        refuse_origin(stream, request, hub);
        return;
    }
    let (status, body) = match hub.control(&request.body) {
        Ok(command) => (
            200,
            serde_json::json!({"ok": true, "command": format!("{command:?}")}),
        ),
        Err(error) => (400, serde_json::json!({"ok": false, "error": error})),
    };
    respond(
        stream,
        status,
        "application/json",
        body.to_string().as_bytes(),
    );
}

fn refuse_origin(stream: &mut TcpStream, request: &Request, hub: &Hub) {
    hub.counters.refused.fetch_add(1, Relaxed);
    let origin = request.header("origin").unwrap_or("none");
    hub.warn(format_args!(
        "monitor: refused {} {} from origin {origin:?} (only the page itself may steer the stream)",
        request.method, request.path
    ));
    respond_text(
        stream,
        403,
        &format!("origin {origin:?} refused: only the monitor page itself may do this"),
    );
}

/// `GET /ws`: checks the origin and the upgrade headers, answers `101`, and hands the
/// socket to the page's loop, its kernel send buffer kept at [`PAGE_SEND_BUFFER`] so
/// that a page that falls behind skips frames instead of seeing old ones.
fn upgrade(mut stream: TcpStream, request: &Request, hub: &Hub, stop: &AtomicBool) {
    if !same_origin(request) {
        refuse_origin(&mut stream, request, hub);
        return;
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
        respond_text(
            &mut stream,
            400,
            "expected a WebSocket upgrade (Upgrade: websocket, Sec-WebSocket-Version: 13)",
        );
        return;
    };
    let Some(queues) = hub.open_page() else {
        hub.counters.refused.fetch_add(1, Relaxed);
        respond_text(
            &mut stream,
            503,
            &format!(
                "{} pages are open already (monitor.max_pages)",
                hub.max_pages
            ),
        );
        return;
    };
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    let head = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
    );
    let _ = socket2::SockRef::from(&stream).set_send_buffer_size(PAGE_SEND_BUFFER);
    if stream.write_all(head.as_bytes()).is_ok() {
        super::page::run(stream, &queues, hub, stop);
    }
    hub.close_page(queues.id);
}

/// A plain-text response.
pub(crate) fn respond_text(stream: &mut TcpStream, status: u16, text: &str) {
    respond(stream, status, "text/plain; charset=utf-8", text.as_bytes());
}

/// Writes a whole response and closes (errors ignored: the client went away).
pub(crate) fn respond(stream: &mut TcpStream, status: u16, content_type: &str, body: &[u8]) {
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
    let head = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nConnection: close\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nX-Frame-Options: DENY\r\nContent-Security-Policy: {}\r\n\r\n",
        body.len(),
        assets::CSP,
    );
    let _ = stream.write_all(head.as_bytes());
    let _ = stream.write_all(body);
    let _ = stream.flush();
    let _ = stream.shutdown(std::net::Shutdown::Write);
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
        let r = read_request(&mut &raw[..]).unwrap();
        assert_eq!((r.method.as_str(), r.path.as_str()), ("POST", "/control"));
        assert_eq!(r.header("host"), Some("127.0.0.1:1"));
        assert_eq!(r.body, b"hello");
        let big = format!(
            "POST / HTTP/1.1\r\nContent-Length: {}\r\n\r\n",
            MAX_CONTROL_BYTES + 1
        );
        assert_eq!(read_request(&mut big.as_bytes()).unwrap_err().0, 413);
        assert_eq!(
            read_request(&mut &b"\x00\x01garbage\r\n\r\n"[..])
                .unwrap_err()
                .0,
            400
        );
        let long = format!("GET / HTTP/1.1\r\nX: {}\r\n", "a".repeat(MAX_HEAD_BYTES));
        assert_eq!(read_request(&mut long.as_bytes()).unwrap_err().0, 431);
        assert_eq!(
            read_request(&mut &b"GET / HTTP/1.1\r\n"[..]).unwrap_err().0,
            400
        );
    }
}
