//! What the server does with each client op: authentication first (with a token), then
//! advertise, subscribe and publish by the topic's role (master samples are mapped here,
//! under the node lock, if the node's one-master rule admits their client; other topics
//! are relayed).

use std::sync::atomic::Ordering::Relaxed;
use std::time::Duration;

use serde_json::Value;

use super::connection::Conn;
use super::handshake::check_credential;
use super::queue::{Client, SubRequest, SubState, level_to_u8, lock};
use super::state::{Shared, wall_stamp};
use crate::net::engine::StampedMasterSample;
use crate::net::node::{MasterError, TopicRole};
use crate::net::protocol::{
    AuthCredential, ClientOp, ErrorKind, Flavour, Level, MsgKind, ProtocolError, decode_empty,
    decode_joint_state, decode_pose_stamped, parse_request, parse_type, publish_frame,
};

/// Most topics one client may advertise, and most it may subscribe to: bounds the memory
/// one (authenticated) client can make the node hold.
pub const MAX_TOPICS_PER_CLIENT: usize = 256;

fn refused(msg: impl Into<String>) -> ProtocolError {
    ProtocolError::new(ErrorKind::Refused, msg)
}

fn too_many(what: &str) -> ProtocolError {
    refused(format!(
        "too many {what} topics for one client (limit {MAX_TOPICS_PER_CLIENT})"
    ))
}

fn valid_topic(topic: &str) -> Result<(), ProtocolError> {
    if topic.is_empty()
        || topic.len() > 256
        || topic.chars().any(|c| c.is_whitespace() || c.is_control())
    {
        return Err(refused(format!("invalid topic name {topic:?}")));
    }
    Ok(())
}

/// Parse and handle one text frame; an error is for the client's `status` reply.
pub(super) fn handle_text(
    shared: &Shared,
    client: &Client,
    conn: &mut Conn,
    text: &str,
) -> Result<(), ProtocolError> {
    let op = parse_request(text)?;
    let (name, id) = (op.op(), op.id().map(str::to_string));
    let ctx = |e: ProtocolError| e.with_request(Some(name), id.as_deref());
    if !conn.authed {
        return match op {
            ClientOp::Auth { credential, .. } => {
                authenticate(shared, client, conn, &credential, id.as_deref()).map_err(ctx)
            }
            _ => Err(ctx(refused(
                "not authenticated: send {\"op\":\"auth\",\"token\":...} first, or connect with ?token=...",
            ))),
        };
    }
    handle_op(shared, client, conn, op).map_err(ctx)
}

/// The `auth` op of a connection that is not authenticated yet. A refusal marks the
/// connection for closing.
fn authenticate(
    shared: &Shared,
    client: &Client,
    conn: &mut Conn,
    credential: &AuthCredential,
    id: Option<&str>,
) -> Result<(), ProtocolError> {
    let expected = shared.cfg.token.as_deref().unwrap_or("");
    if let Err(why) = check_credential(expected, credential) {
        conn.failed_auth = true;
        return Err(refused(why));
    }
    conn.authed = true;
    client.status(Level::Info, "authenticated", id, &shared.counters.dropped);
    Ok(())
}

fn handle_op(
    shared: &Shared,
    client: &Client,
    conn: &mut Conn,
    op: ClientOp,
) -> Result<(), ProtocolError> {
    match op {
        ClientOp::Auth { id, .. } => {
            client.status(
                Level::Info,
                "already authenticated",
                id.as_deref(),
                &shared.counters.dropped,
            );
            Ok(())
        }
        ClientOp::SetLevel { level, .. } => {
            client.level.store(level_to_u8(level), Relaxed);
            Ok(())
        }
        ClientOp::Advertise {
            topic, msg_type, ..
        } => advertise(shared, conn, topic, msg_type),
        ClientOp::Unadvertise { topic, .. } => match conn.advertised.remove(&topic) {
            Some(_) => Ok(()),
            None => Err(refused(format!(
                "{topic} was not advertised by this client"
            ))),
        },
        ClientOp::Publish { topic, msg, id } => {
            publish(shared, client, conn, &topic, msg, id.as_deref())
        }
        ClientOp::Subscribe {
            id,
            topic,
            msg_type,
            throttle_rate_ms,
            queue_length,
        } => {
            let sub = SubRequest {
                id,
                throttle: Duration::from_millis(u64::from(throttle_rate_ms)),
                queue_length: (queue_length as usize).min(shared.cfg.client_queue),
            };
            subscribe(shared, client, topic, msg_type.as_deref(), sub)
        }
        ClientOp::Unsubscribe { id, topic } => unsubscribe(shared, client, topic, id),
    }
}

fn wrong_type(topic: &str, kind: MsgKind, msg_type: &str) -> ProtocolError {
    refused(format!(
        "{topic} has type {} (or {}), not {msg_type:?}",
        kind.type_name(Flavour::Ros1),
        kind.type_name(Flavour::Ros2)
    ))
}

fn advertise(
    shared: &Shared,
    conn: &mut Conn,
    topic: String,
    msg_type: String,
) -> Result<(), ProtocolError> {
    valid_topic(&topic)?;
    match shared.cfg.node.topics.role(&topic) {
        Some(TopicRole::Output(_)) => Err(refused(format!(
            "{topic} is published by this node; clients may only subscribe"
        ))),
        Some(TopicRole::Input(kind)) => match parse_type(&msg_type) {
            Some((k, _)) if k == kind => {
                conn.advertised.insert(topic, msg_type);
                Ok(())
            }
            _ => Err(wrong_type(&topic, kind, &msg_type)),
        },
        None => {
            if msg_type.is_empty() {
                return Err(refused("advertise needs a type"));
            }
            if conn.advertised.len() >= MAX_TOPICS_PER_CLIENT
                && !conn.advertised.contains_key(&topic)
            {
                return Err(too_many("advertised"));
            }
            conn.advertised.insert(topic, msg_type);
            Ok(())
        }
    }
}

/// The output flavour of a subscription: from its type name, else the server's default.
/// A node topic must be asked for with its own type.
fn subscription_flavour(
    shared: &Shared,
    topic: &str,
    msg_type: Option<&str>,
) -> Result<Flavour, ProtocolError> {
    Ok(match (shared.cfg.node.topics.role(topic), msg_type) {
        (Some(TopicRole::Input(kind) | TopicRole::Output(kind)), Some(t)) => match parse_type(t) {
            Some((k, flavour)) if k == kind => flavour,
            _ => return Err(wrong_type(topic, kind, t)),
        },
        (_, Some(t)) => parse_type(t).map_or(shared.cfg.default_flavour, |(_, f)| f),
        (_, None) => shared.cfg.default_flavour,
    })
}

fn subscribe(
    shared: &Shared,
    client: &Client,
    topic: String,
    msg_type: Option<&str>,
    sub: SubRequest,
) -> Result<(), ProtocolError> {
    valid_topic(&topic)?;
    let flavour = subscription_flavour(shared, &topic, msg_type)?;
    let new_topic = {
        let mut q = lock(&client.q);
        if q.subs.len() >= MAX_TOPICS_PER_CLIENT && !q.subs.contains_key(&topic) {
            return Err(too_many("subscribed"));
        }
        let st = q
            .subs
            .entry(topic.clone())
            .or_insert_with(|| SubState::new(flavour));
        let new_topic = st.requests.is_empty();
        st.add(flavour, sub);
        new_topic
    };
    if new_topic {
        let me = lock(&shared.clients).get(&client.id).cloned();
        if let Some(me) = me {
            let mut hub = shared.hub.write().unwrap_or_else(|e| e.into_inner());
            let v = hub.entry(topic).or_default();
            if !v.iter().any(|c| c.id == me.id) {
                v.push(me);
            }
        }
    }
    Ok(())
}

fn unsubscribe(
    shared: &Shared,
    client: &Client,
    topic: String,
    id: Option<String>,
) -> Result<(), ProtocolError> {
    let gone = {
        let mut q = lock(&client.q);
        let Some(st) = q.subs.get_mut(&topic) else {
            return Err(refused(format!("not subscribed to {topic}")));
        };
        match &id {
            // rosbridge: an unknown id unsubscribes nothing.
            Some(_) if st.requests.iter().any(|r| r.id == id) => st.requests.retain(|r| r.id != id),
            Some(_) => {
                return Err(refused(format!(
                    "no subscription of {topic} with id {:?}",
                    id.as_deref().unwrap_or("")
                )));
            }
            None => st.requests.clear(),
        }
        st.recompute();
        let gone = st.requests.is_empty();
        if gone {
            q.subs.remove(&topic);
        }
        gone
    };
    if gone {
        let mut hub = shared.hub.write().unwrap_or_else(|e| e.into_inner());
        if let Some(v) = hub.get_mut(&topic) {
            v.retain(|c| c.id != client.id);
            if v.is_empty() {
                hub.remove(&topic);
            }
        }
    }
    Ok(())
}

/// Pass a message on to the topic's subscribers as it came.
fn relay(shared: &Shared, topic: &str, msg: &Value) {
    shared.fan_out(topic, &|_| publish_frame(topic, msg));
}

fn publish(
    shared: &Shared,
    client: &Client,
    conn: &mut Conn,
    topic: &str,
    msg: Value,
    id: Option<&str>,
) -> Result<(), ProtocolError> {
    if *topic == shared.cfg.node.topics.take_master {
        return take_master(shared, client, conn, &msg, id);
    }
    match shared.cfg.node.topics.role(topic) {
        Some(TopicRole::Output(_)) => Err(refused(format!(
            "{topic} is published by this node; clients may only subscribe"
        ))),
        Some(TopicRole::Input(MsgKind::PoseStamped)) => publish_master(shared, conn, topic, msg),
        Some(TopicRole::Input(MsgKind::JointState)) => {
            let relay_copy = shared.has_subscribers(topic).then(|| msg.clone());
            let js = decode_joint_state(msg, wall_stamp())?;
            let used = lock(&shared.node).joint_states(&js);
            if let Some(m) = relay_copy {
                relay(shared, topic, &m);
            }
            used.map(|_| ())
                .map_err(|e| refused(format!("joint state not used: {e}")))
        }
        Some(TopicRole::Input(_)) => {
            decode_empty(&msg)?;
            lock(&shared.node).reclutch();
            client.status(
                Level::Info,
                "re-clutch: bias offsets (eq 30) are captured at the next master sample",
                None,
                &shared.counters.dropped,
            );
            relay(shared, topic, &msg);
            Ok(())
        }
        None => {
            if !conn.advertised.contains_key(topic) {
                return Err(refused(format!(
                    "{topic} is not a node topic and was not advertised by this client"
                )));
            }
            relay(shared, topic, &msg);
            Ok(())
        }
    }
}

/// A master sample: decoded, then, if the node admits its client (the one-master rule),
/// relayed to watchers and mapped now (arrival mode; the outputs are queued before the
/// node lock is released, so they leave in mapping order) or stored for the next tick
/// (fixed rate). A refused sample is neither relayed nor mapped.
fn publish_master(
    shared: &Shared,
    conn: &Conn,
    topic: &str,
    msg: Value,
) -> Result<(), ProtocolError> {
    let relay_copy = shared.has_subscribers(topic).then(|| msg.clone());
    let pose = decode_pose_stamped(msg, wall_stamp())?;
    shared.counters.master_samples.fetch_add(1, Relaxed);
    let sample = StampedMasterSample {
        header: pose.header,
        p_m: pose.position,
        r_m: pose.orientation,
    };
    let now = shared.now_ns();
    let mut node = lock(&shared.node);
    // Watchers see the input before the outputs computed from it (both under the node
    // lock, so in the order the samples were admitted).
    let relay_input = |m: Option<Value>| {
        if let Some(m) = m {
            relay(shared, topic, &m);
        }
    };
    let result = if shared.cfg.rate_hz.is_some() {
        node.store_master_from(&conn.me, sample, now)
            .map(|()| relay_input(relay_copy))
    } else {
        match node.on_master_from(&conn.me, &sample, now) {
            Ok(out) => {
                relay_input(relay_copy);
                shared.publish_outputs(&out);
                Ok(())
            }
            Err(e @ MasterError::Engine(_)) => {
                relay_input(relay_copy);
                Err(e)
            }
            Err(e) => Err(e),
        }
    };
    result.map_err(|e| refused(e.to_string()))
}

/// The takeover op: a publish on the take-over topic (`std_msgs/Empty`). Only a client
/// authenticated with the server's token may take the master input over; the reply is an
/// info status naming the previous owner.
fn take_master(
    shared: &Shared,
    client: &Client,
    conn: &Conn,
    msg: &Value,
    id: Option<&str>,
) -> Result<(), ProtocolError> {
    decode_empty(msg)?;
    if shared.cfg.node.allow_multiple_masters {
        client.status(
            Level::Info,
            "every client's master samples are mapped (--allow-multiple-masters): nothing to take over",
            id,
            &shared.counters.dropped,
        );
        return Ok(());
    }
    // With a token, every op after the handshake comes from an authenticated client;
    // without one nobody is, and a takeover would be open to anyone.
    let authenticated = shared.cfg.token.is_some() && conn.authed;
    let now = shared.now_ns();
    let previous = lock(&shared.node)
        .take_master(&conn.me, authenticated, now)
        .map_err(|e| refused(e.to_string()))?;
    let text = match previous {
        Some(p) => format!("master input taken over from {p}: {} owns it now", conn.me),
        None => format!("{} owns the master input", conn.me),
    };
    client.status(Level::Info, &text, id, &shared.counters.dropped);
    Ok(())
}
