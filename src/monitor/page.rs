//! One open page: its WebSocket, on its own thread. The socket is non-blocking and its
//! write buffer bounded, so a page that stops reading loses frames (counted), never
//! holds up the frame thread, the other pages or the stream.

use super::hub::{Hub, PageQueues};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::Duration;
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Error, Message, WebSocket};

/// Bytes a page's socket may have waiting to be written before frames are skipped.
const MAX_PENDING_BYTES: usize = 64 * 1024;
/// The largest message a page may send, bytes (control messages are tiny).
const MAX_INCOMING_BYTES: usize = 64 * 1024;
/// How long the loop waits for something to send before reading what the page sent.
const TICK: Duration = Duration::from_millis(10);

/// Serves the page until it closes, the socket fails, or `stop`.
pub(crate) fn run(stream: TcpStream, queues: &PageQueues, hub: &Hub, stop: &AtomicBool) {
    let config = WebSocketConfig::default()
        .write_buffer_size(0)
        .max_write_buffer_size(MAX_PENDING_BYTES)
        .max_message_size(Some(MAX_INCOMING_BYTES))
        .max_frame_size(Some(MAX_INCOMING_BYTES));
    let mut ws = WebSocket::from_raw_socket(stream, Role::Server, Some(config));
    // The hello goes out while the socket still blocks (with its write timeout).
    if ws.send(Message::text(hub.hello.clone())).is_err()
        || ws.get_ref().set_nonblocking(true).is_err()
    {
        return;
    }
    while !stop.load(Relaxed) {
        let outgoing = crossbeam_channel::select! {
            recv(queues.status) -> s => s.ok().map(Message::Text),
            recv(queues.frames) -> f => f.ok().map(Message::Binary),
            default(TICK) => None,
        };
        if let Some(message) = outgoing {
            match ws.write(message) {
                Ok(()) => {}
                Err(Error::WriteBufferFull(_)) => {
                    hub.counters.frames_skipped.fetch_add(1, Relaxed);
                }
                Err(Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                Err(_) => return,
            }
        }
        match ws.flush() {
            Ok(()) => {}
            Err(Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(_) => return,
        }
        if !read_all(&mut ws, hub) {
            return;
        }
    }
    let _ = ws.close(None);
    let _ = ws.flush();
}

/// Reads whatever the page sent (control messages as text; pings are answered by
/// tungstenite); false when the connection is over.
fn read_all(ws: &mut WebSocket<TcpStream>, hub: &Hub) -> bool {
    loop {
        match ws.read() {
            Ok(Message::Text(text)) => {
                // The answer to a WebSocket control message is the next status.
                let _ = hub.control(text.as_bytes());
            }
            Ok(Message::Binary(_)) => {
                let e = super::message::PageMalformed::Shape("a binary message".into());
                hub.counters.malformed.fetch_add(1, Relaxed);
                hub.setup.telemetry.control_malformed.fetch_add(1, Relaxed);
                hub.warn(format_args!("monitor: dropped a page message: {e}"));
            }
            Ok(_) => {}
            Err(Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => return true,
            Err(Error::Capacity(e)) => {
                hub.counters.malformed.fetch_add(1, Relaxed);
                hub.warn(format_args!(
                    "monitor: a page sent too much ({e}); closing it"
                ));
                return false;
            }
            Err(_) => return false,
        }
    }
}
