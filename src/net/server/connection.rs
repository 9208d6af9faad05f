//! The tasks of one connection: handshake, the reader (frames in, dispatched) and the
//! writer (the client's queue out), and the error replies and closes they send.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::pin::pin;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::protocol::CloseFrame;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::{self, Message, Utf8Bytes};

use super::dispatch::handle_text;
use super::handshake::{Admitted, accept};
use super::queue::{Client, lock};
use super::state::Shared;
use crate::net::node::ClientRef;
use crate::net::protocol::{ErrorKind, Level, ProtocolError};

/// One connection from handshake to goodbye: a reader and a writer task, then the client
/// is forgotten everywhere.
pub(super) async fn connection(shared: Arc<Shared>, stream: TcpStream, addr: SocketAddr) {
    // Latency: never let Nagle hold a 300-byte pose back.
    let _ = stream.set_nodelay(true);
    let cfg = &shared.cfg;
    let full = lock(&shared.clients).len() >= cfg.max_clients;
    let Some(Admitted { ws, token_ok }) = accept(cfg, stream, full).await else {
        shared.counters.rejected.fetch_add(1, Relaxed);
        return;
    };
    let id = shared.next_id.fetch_add(1, Relaxed);
    let client = Arc::new(Client::new(id, addr, cfg.client_queue));
    lock(&shared.clients).insert(id, client.clone());
    shared.counters.clients_total.fetch_add(1, Relaxed);

    let (sink, stream) = ws.split();
    let mut writer = pin!(writer_loop(shared.clone(), client.clone(), sink));
    let mut reader = pin!(reader_loop(
        shared.clone(),
        client.clone(),
        stream,
        token_ok
    ));
    tokio::select! {
        _ = &mut reader => {
            client.request_close(CloseFrame { code: CloseCode::Normal, reason: "".into() });
            let _ = tokio::time::timeout(Duration::from_secs(1), &mut writer).await;
        }
        _ = &mut writer => {}
    }
    // Vanished or closed: forget it everywhere; if it owned the master input, the next
    // publisher takes it.
    lock(&shared.clients).remove(&id);
    lock(&shared.node).client_gone(id);
    let mut hub = shared.hub.write().unwrap_or_else(|e| e.into_inner());
    for subs in hub.values_mut() {
        subs.retain(|c| c.id != id);
    }
    hub.retain(|_, v| !v.is_empty());
}

type WsSink =
    futures_util::stream::SplitSink<tokio_tungstenite::WebSocketStream<TcpStream>, Message>;
type WsStream = futures_util::stream::SplitStream<tokio_tungstenite::WebSocketStream<TcpStream>>;

/// Write what the client's queue holds; close on request or at shutdown.
async fn writer_loop(shared: Arc<Shared>, client: Arc<Client>, mut sink: WsSink) {
    let mut shutdown = shared.shutdown.subscribe();
    let mut batch: Vec<Utf8Bytes> = Vec::new();
    loop {
        let t = client.take(&mut batch, Instant::now(), shared.cfg.drop_report_interval);
        if !batch.is_empty() {
            let n = batch.len() as u64;
            for f in batch.drain(..) {
                if sink.feed(Message::Text(f)).await.is_err() {
                    return;
                }
            }
            if sink.flush().await.is_err() {
                return;
            }
            client.msgs_out.fetch_add(n, Relaxed);
            shared.counters.msgs_out.fetch_add(n, Relaxed);
            continue;
        }
        if let Some(frame) = t.close {
            let _ = sink.send(Message::Close(Some(frame))).await;
            return;
        }
        let due = async {
            match t.next_due {
                Some(at) => tokio::time::sleep_until(at.into()).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = client.notify.notified() => {}
            _ = due => {}
            _ = async { let _ = shutdown.wait_for(|s| *s).await; } => {
                let _ = sink
                    .send(Message::Close(Some(CloseFrame {
                        code: CloseCode::Away,
                        reason: "server shutting down".into(),
                    })))
                    .await;
                return;
            }
        }
    }
}

/// Per-connection protocol state.
pub(super) struct Conn {
    /// The client as the node sees it (id and address), for the one-master rule.
    pub(super) me: ClientRef,
    pub(super) authed: bool,
    /// A wrong token was sent: the connection is closed (1008) after the error.
    pub(super) failed_auth: bool,
    /// topic → advertised type.
    pub(super) advertised: HashMap<String, String>,
}

/// Read and dispatch the client's frames; close on an auth timeout, a wrong token or an
/// oversized frame.
async fn reader_loop(shared: Arc<Shared>, client: Arc<Client>, mut stream: WsStream, authed: bool) {
    let mut conn = Conn {
        me: ClientRef {
            id: client.id,
            addr: client.addr.to_string(),
        },
        authed,
        failed_auth: false,
        advertised: HashMap::new(),
    };
    let auth_deadline = tokio::time::Instant::now() + shared.cfg.auth_timeout;
    loop {
        let next = if conn.authed {
            stream.next().await
        } else {
            match tokio::time::timeout_at(auth_deadline, stream.next()).await {
                Ok(next) => next,
                Err(_) => {
                    let why = format!(
                        "not authenticated within {:.1} s: closing",
                        shared.cfg.auth_timeout.as_secs_f64()
                    );
                    refuse_and_close(&shared, &client, why, CloseCode::Policy, "auth timeout");
                    return;
                }
            }
        };
        let Some(msg) = next else { return };
        match msg {
            Ok(Message::Text(t)) => {
                client.msgs_in.fetch_add(1, Relaxed);
                shared.counters.msgs_in.fetch_add(1, Relaxed);
                if let Err(e) = handle_text(&shared, &client, &mut conn, t.as_str()) {
                    reply_error(&shared, &client, &e);
                    if conn.failed_auth {
                        client.request_close(CloseFrame {
                            code: CloseCode::Policy,
                            reason: "wrong token".into(),
                        });
                        return;
                    }
                }
            }
            Ok(Message::Binary(_)) => {
                client.msgs_in.fetch_add(1, Relaxed);
                shared.counters.msgs_in.fetch_add(1, Relaxed);
                reply_error(
                    &shared,
                    &client,
                    &ProtocolError::new(
                        ErrorKind::Refused,
                        "binary frames (CBOR/BSON) are not supported; send JSON text",
                    ),
                );
            }
            Ok(Message::Close(_)) => return,
            Ok(_) => {} // ping/pong: tungstenite answers pings itself
            Err(tungstenite::Error::Capacity(e)) => {
                // The rest of the oversized frame is still on the wire: the stream cannot
                // be resynchronised, so report and close with 1009 (message too big).
                let why = format!(
                    "frame refused: {e} (limit {} bytes)",
                    shared.cfg.max_frame_bytes
                );
                refuse_and_close(&shared, &client, why, CloseCode::Size, "frame too large");
                return;
            }
            Err(_) => return,
        }
    }
}

/// A `status` error to the client, then a close frame with `code`.
fn refuse_and_close(
    shared: &Shared,
    client: &Client,
    why: String,
    code: CloseCode,
    reason: &'static str,
) {
    reply_error(shared, client, &ProtocolError::new(ErrorKind::Refused, why));
    client.request_close(CloseFrame {
        code,
        reason: reason.into(),
    });
}

/// A `status` error to the client (if its level wants errors), counted.
pub(super) fn reply_error(shared: &Shared, client: &Client, error: &ProtocolError) {
    client.errors.fetch_add(1, Relaxed);
    shared.counters.errors.fetch_add(1, Relaxed);
    client.status(
        Level::Error,
        &error.to_string(),
        error.id.as_deref(),
        &shared.counters.dropped,
    );
}
