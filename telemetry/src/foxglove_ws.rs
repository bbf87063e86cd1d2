//! A server of the Foxglove WebSocket protocol (`foxglove.websocket.v1`), the protocol Foxglove,
//! Lichtblick and PlotJuggler open as a "Foxglove WebSocket" connection: JSON `serverInfo` and
//! `advertise` on connect, the client's `subscribe` / `unsubscribe`, and each message as a binary
//! frame `[0x01][subscription id u32][log time ns u64][payload]`, little endian.
//!
//! Written here rather than taken from Foxglove's Rust SDK: the SDK's server only negotiates
//! `foxglove.sdk.v1`, which Lichtblick and the `@foxglove/ws-protocol` client do not offer.
//!
//! Every client has its own thread and a bounded queue. [`Server::publish`] never waits for a
//! client: when a client's queue is full its oldest message is dropped and counted, and the
//! client is told so in a `status` message, as Foxglove shows in its problems list.

use std::collections::{HashMap, VecDeque};
use std::io::ErrorKind;
use std::net::{TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::{Message, WebSocket};

/// The subprotocol a client must offer.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// One advertised channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    pub topic: String,
    /// Message encoding (`cdr`).
    pub encoding: String,
    pub schema_name: String,
    pub schema: String,
    /// Schema encoding (`ros2msg`).
    pub schema_encoding: String,
}

#[derive(Debug, Default)]
struct ClientState {
    /// Subscription id by channel id.
    subscriptions: HashMap<u32, u32>,
    queue: VecDeque<Vec<u8>>,
    dropped: u64,
}

#[derive(Debug)]
struct Shared {
    channels: Vec<Channel>,
    clients: Mutex<Vec<Arc<Mutex<ClientState>>>>,
    backlog: usize,
    dropped: AtomicU64,
    served: AtomicU64,
    stop: AtomicBool,
    session_id: String,
}

/// Totals over the server's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServerStats {
    pub clients_now: usize,
    /// Clients that completed the handshake.
    pub clients_served: u64,
    /// Messages dropped from slow clients' queues.
    pub dropped: u64,
}

/// A running server; channels are fixed when it starts, their ids are their indices.
#[derive(Debug)]
pub struct Server {
    shared: Arc<Shared>,
    port: u16,
    acceptor: Option<JoinHandle<()>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn server_info(session_id: &str) -> String {
    serde_json::json!({
        "op": "serverInfo",
        "name": "quadexec",
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": session_id,
    })
    .to_string()
}

fn advertise(channels: &[Channel]) -> String {
    let channels: Vec<serde_json::Value> = channels
        .iter()
        .enumerate()
        .map(|(id, c)| {
            serde_json::json!({
                "id": id,
                "topic": c.topic,
                "encoding": c.encoding,
                "schemaName": c.schema_name,
                "schema": c.schema,
                "schemaEncoding": c.schema_encoding,
            })
        })
        .collect();
    serde_json::json!({ "op": "advertise", "channels": channels }).to_string()
}

fn status(level: u8, message: &str) -> String {
    serde_json::json!({ "op": "status", "level": level, "message": message }).to_string()
}

/// Applies one client text message (`subscribe` / `unsubscribe`; other operations are not
/// offered and are ignored) and returns a status message for the client, if any.
fn apply(text: &str, channels: usize, state: &mut ClientState) -> Option<String> {
    let Ok(msg) = serde_json::from_str::<serde_json::Value>(text) else {
        return Some(status(2, "not a JSON message"));
    };
    let ids = |key: &str| msg[key].as_array().cloned().unwrap_or_default();
    match msg["op"].as_str() {
        Some("subscribe") => {
            for s in ids("subscriptions") {
                let (Some(id), Some(channel)) = (s["id"].as_u64(), s["channelId"].as_u64()) else { continue };
                if channel as usize >= channels {
                    return Some(status(1, &format!("channel {channel} is not available")));
                }
                state.subscriptions.insert(channel as u32, id as u32);
            }
        }
        Some("unsubscribe") => {
            for id in ids("subscriptionIds").iter().filter_map(serde_json::Value::as_u64) {
                state.subscriptions.retain(|_, s| u64::from(*s) != id);
            }
        }
        _ => {}
    }
    None
}

fn handshake(stream: TcpStream) -> Option<WebSocket<TcpStream>> {
    let check = |req: &Request, mut res: Response| -> Result<Response, ErrorResponse> {
        let offered = req.headers().get_all("sec-websocket-protocol");
        if offered.iter().any(|h| h.to_str().unwrap_or_default().split(',').any(|p| p.trim() == SUBPROTOCOL)) {
            res.headers_mut().insert("sec-websocket-protocol", SUBPROTOCOL.parse().expect("a valid header value"));
            return Ok(res);
        }
        let mut refusal = ErrorResponse::new(Some(format!("offer the {SUBPROTOCOL} subprotocol")));
        *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
        Err(refusal)
    };
    tungstenite::accept_hdr(stream, check).ok()
}

/// One client's connection: writes its queue, reads its requests, until it or the server closes.
fn serve_client(shared: &Shared, mut ws: WebSocket<TcpStream>, state: &Mutex<ClientState>) {
    let greet = [server_info(&shared.session_id), advertise(&shared.channels)];
    if greet.into_iter().any(|m| ws.send(Message::text(m)).is_err()) {
        return;
    }
    let mut reported_drops = 0;
    let mut last_report = Instant::now();
    let mut batch = VecDeque::new();
    while !shared.stop.load(Ordering::Relaxed) {
        let drops = {
            let mut c = lock(state);
            std::mem::swap(&mut batch, &mut c.queue);
            c.dropped
        };
        let mut failed = false;
        if drops > reported_drops && last_report.elapsed() >= Duration::from_secs(1) {
            failed |= ws.write(Message::text(status(1, &format!("this viewer fell behind: {drops} messages dropped so far")))).is_err();
            reported_drops = drops;
            last_report = Instant::now();
        }
        for frame in batch.drain(..) {
            failed |= ws.write(Message::binary(frame)).is_err();
        }
        if failed || ws.flush().is_err() {
            break;
        }
        match ws.read() {
            Ok(Message::Text(t)) => {
                let reply = apply(t.as_str(), shared.channels.len(), &mut lock(state));
                if let Some(r) = reply
                    && ws.send(Message::text(r)).is_err()
                {
                    break;
                }
            }
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e)) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => break,
        }
    }
    let _ = ws.close(None);
    let _ = ws.flush();
}

impl Server {
    /// Listens on `host:port` (port 0: any free port) and serves `channels`; each client's
    /// queue holds up to `backlog` messages.
    pub fn start(host: &str, port: u16, channels: Vec<Channel>, backlog: usize) -> Result<Self, String> {
        let addr = (host, port).to_socket_addrs().map_err(|e| format!("{host}:{port}: {e}"))?.next().ok_or_else(|| format!("{host}:{port}: no address"))?;
        let listener = TcpListener::bind(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        listener.set_nonblocking(true).map_err(|e| e.to_string())?;
        let port = listener.local_addr().map_err(|e| e.to_string())?.port();
        let session_id = format!("{:?}", std::time::SystemTime::now());
        let shared = Arc::new(Shared {
            channels,
            clients: Mutex::new(Vec::new()),
            backlog,
            dropped: AtomicU64::new(0),
            served: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            session_id,
        });
        let s = shared.clone();
        let acceptor = std::thread::Builder::new()
            .name("foxglove-accept".into())
            .spawn(move || {
                while !s.stop.load(Ordering::Relaxed) {
                    let Ok((stream, _)) = listener.accept() else {
                        std::thread::sleep(Duration::from_millis(20));
                        continue;
                    };
                    let s = s.clone();
                    let _ = std::thread::Builder::new().name("foxglove-client".into()).spawn(move || {
                        let _ = stream.set_nonblocking(false);
                        let _ = stream.set_nodelay(true);
                        let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
                        let _ = stream.set_write_timeout(Some(Duration::from_secs(5)));
                        let Some(ws) = handshake(stream) else { return };
                        // From here on a read only polls for requests between batches of writes.
                        let _ = ws.get_ref().set_read_timeout(Some(Duration::from_millis(5)));
                        s.served.fetch_add(1, Ordering::Relaxed);
                        let state = Arc::new(Mutex::new(ClientState::default()));
                        lock(&s.clients).push(state.clone());
                        serve_client(&s, ws, &state);
                        lock(&s.clients).retain(|c| !Arc::ptr_eq(c, &state));
                    });
                }
            })
            .map_err(|e| e.to_string())?;
        Ok(Self { shared, port, acceptor: Some(acceptor) })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Sends one message of channel `channel` (its index) to every client subscribed to it.
    pub fn publish(&self, channel: usize, log_time_ns: u64, payload: &[u8]) {
        for client in lock(&self.shared.clients).iter() {
            let mut c = lock(client);
            let Some(&subscription) = c.subscriptions.get(&(channel as u32)) else { continue };
            let mut frame = Vec::with_capacity(13 + payload.len());
            frame.push(1);
            frame.extend_from_slice(&subscription.to_le_bytes());
            frame.extend_from_slice(&log_time_ns.to_le_bytes());
            frame.extend_from_slice(payload);
            if c.queue.len() >= self.shared.backlog {
                c.queue.pop_front();
                c.dropped += 1;
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            }
            c.queue.push_back(frame);
        }
    }

    /// Clients now and over the server's life, and the messages dropped for slow ones.
    pub fn stats(&self) -> ServerStats {
        ServerStats {
            clients_now: lock(&self.shared.clients).len(),
            clients_served: self.shared.served.load(Ordering::Relaxed),
            dropped: self.shared.dropped.load(Ordering::Relaxed),
        }
    }

    /// Stops accepting, closes every connection (after sending what is queued), and waits for
    /// the acceptor.
    pub fn stop(mut self) {
        // Let the client threads send what is queued before they see the stop flag.
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline && lock(&self.shared.clients).iter().any(|c| !lock(c).queue.is_empty()) {
            std::thread::sleep(Duration::from_millis(10));
        }
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(a) = self.acceptor.take() {
            let _ = a.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channels() -> Vec<Channel> {
        ["/q/a", "/q/b"]
            .iter()
            .map(|t| Channel {
                topic: (*t).to_owned(),
                encoding: "cdr".into(),
                schema_name: "std_msgs/msg/Empty".into(),
                schema: String::new(),
                schema_encoding: "ros2msg".into(),
            })
            .collect()
    }

    /// A client that sends its handshake `delay` after connecting.
    fn connect_after(port: u16, protocol: &str, delay: Duration) -> Result<WebSocket<TcpStream>, String> {
        use tungstenite::client::IntoClientRequest;
        let mut req = format!("ws://127.0.0.1:{port}").into_client_request().unwrap();
        req.headers_mut().insert("sec-websocket-protocol", protocol.parse().unwrap());
        let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
        stream.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        std::thread::sleep(delay);
        tungstenite::client(req, stream).map(|(ws, _)| ws).map_err(|e| e.to_string())
    }

    fn connect(port: u16, protocol: &str) -> Result<WebSocket<TcpStream>, String> {
        connect_after(port, protocol, Duration::ZERO)
    }

    fn text(ws: &mut WebSocket<TcpStream>) -> serde_json::Value {
        match ws.read().unwrap() {
            Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
            other => panic!("expected text, got {other:?}"),
        }
    }

    #[test]
    fn a_client_is_greeted_subscribes_and_gets_binary_frames_of_its_subscription_only() {
        let server = Server::start("127.0.0.1", 0, channels(), 16).unwrap();
        let mut ws = connect(server.port(), "foxglove.websocket.v1").unwrap();
        assert_eq!(text(&mut ws)["op"], "serverInfo");
        let adv = text(&mut ws);
        assert_eq!(adv["op"], "advertise");
        assert_eq!(adv["channels"][1]["topic"], "/q/b");
        assert_eq!(adv["channels"][1]["id"], 1);
        assert_eq!(adv["channels"][1]["schemaEncoding"], "ros2msg");
        ws.send(Message::text(r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":1}]}"#)).unwrap();
        while server.stats().clients_now == 0 || server.shared.clients.lock().unwrap().iter().all(|c| c.lock().unwrap().subscriptions.is_empty()) {
            std::thread::sleep(Duration::from_millis(5));
        }
        server.publish(0, 1, b"not subscribed");
        server.publish(1, 0x0102030405060708, b"hello");
        let Message::Binary(frame) = ws.read().unwrap() else { panic!("binary frame") };
        let mut want = vec![1, 7, 0, 0, 0, 8, 7, 6, 5, 4, 3, 2, 1];
        want.extend(b"hello");
        assert_eq!(frame.as_ref(), want.as_slice());
        ws.send(Message::text(r#"{"op":"subscribe","subscriptions":[{"id":8,"channelId":9}]}"#)).unwrap();
        assert_eq!(text(&mut ws)["level"], 1, "an unknown channel is reported");
        server.stop();
    }

    #[test]
    fn a_client_slow_to_send_its_handshake_is_still_served() {
        let server = Server::start("127.0.0.1", 0, channels(), 16).unwrap();
        let mut ws = connect_after(server.port(), SUBPROTOCOL, Duration::from_millis(200)).unwrap();
        assert_eq!(text(&mut ws)["op"], "serverInfo");
        server.stop();
    }

    #[test]
    fn a_client_without_the_subprotocol_is_refused() {
        let server = Server::start("127.0.0.1", 0, channels(), 16).unwrap();
        let err = connect(server.port(), "foxglove.sdk.v1").unwrap_err();
        assert!(err.contains("400"), "{err}");
        server.stop();
    }

    #[test]
    fn a_full_queue_drops_its_oldest_message_and_counts_it() {
        let mut state = ClientState::default();
        assert_eq!(apply(r#"{"op":"subscribe","subscriptions":[{"id":3,"channelId":0}]}"#, 2, &mut state), None);
        assert_eq!(state.subscriptions.get(&0), Some(&3));
        apply(r#"{"op":"unsubscribe","subscriptionIds":[3]}"#, 2, &mut state);
        assert!(state.subscriptions.is_empty());
        assert!(apply("nope", 2, &mut state).is_some());

        // Publishing into a client that never reads: the queue stays at the backlog.
        let server = Server::start("127.0.0.1", 0, channels(), 4).unwrap();
        let client = Arc::new(Mutex::new(ClientState { subscriptions: HashMap::from([(0, 1)]), ..Default::default() }));
        server.shared.clients.lock().unwrap().push(client.clone());
        for i in 0..10u8 {
            server.publish(0, 0, &[i]);
        }
        let c = client.lock().unwrap();
        assert_eq!((c.queue.len(), c.dropped), (4, 6));
        assert_eq!(c.queue.front().unwrap()[13], 6, "the oldest were dropped");
        drop(c);
        assert_eq!(server.stats().dropped, 6);
        client.lock().unwrap().queue.clear();
        server.stop();
    }
}
