//! Admission: the websocket handshake (client limit, browser `Origin` allow-list, a
//! `?token=` in the URL) and the credential check of the `auth` op.

use std::time::{SystemTime, UNIX_EPOCH};

use tokio::net::TcpStream;
use tokio_tungstenite::WebSocketStream;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{StatusCode, Uri};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;

use super::config::ServerConfig;
use crate::net::auth;
use crate::net::protocol::AuthCredential;
use crate::url_query;

/// A websocket that passed the handshake, and whether its URL carried the right token.
pub(super) struct Admitted {
    pub(super) ws: WebSocketStream<TcpStream>,
    pub(super) token_ok: bool,
}

/// Run the handshake under the server's rules; `None` when it failed, was refused or
/// timed out. `full`: the server already has its most clients (refused with 503).
pub(super) async fn accept(cfg: &ServerConfig, stream: TcpStream, full: bool) -> Option<Admitted> {
    let mut token_ok = cfg.token.is_none();
    let ws_cfg = WebSocketConfig::default()
        .max_message_size(Some(cfg.max_frame_bytes))
        .max_frame_size(Some(cfg.max_frame_bytes));
    let callback = |req: &Request, resp: Response| -> Result<Response, ErrorResponse> {
        if full {
            return Err(http_error(
                StatusCode::SERVICE_UNAVAILABLE,
                "too many clients",
            ));
        }
        if let Some(origin) = req.headers().get("origin") {
            let origin = origin.to_str().unwrap_or("");
            if !origin_allowed(origin, &cfg.allowed_origins) {
                return Err(http_error(StatusCode::FORBIDDEN, "origin not allowed"));
            }
        }
        if let Some(expected) = &cfg.token
            && let Some(given) = query_token(req.uri())
        {
            if ct_eq(&given, expected) {
                token_ok = true;
            } else {
                return Err(http_error(StatusCode::UNAUTHORIZED, "wrong token"));
            }
        }
        Ok(resp)
    };
    let handshake = tokio_tungstenite::accept_hdr_async_with_config(stream, callback, Some(ws_cfg));
    match tokio::time::timeout(cfg.handshake_timeout, handshake).await {
        Ok(Ok(ws)) => Some(Admitted { ws, token_ok }),
        _ => None,
    }
}

/// Check the credential of an `auth` op against the server's token; the error says why
/// it was refused.
pub(super) fn check_credential(expected: &str, credential: &AuthCredential) -> Result<(), String> {
    match credential {
        AuthCredential::Token(token) => {
            if ct_eq(token, expected) {
                Ok(())
            } else {
                Err("wrong token".to_string())
            }
        }
        AuthCredential::Mac(mac) => {
            let now_s = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs_f64())
                .unwrap_or(0.0);
            auth::check_mac(expected, mac, now_s).map_err(|e| e.to_string())
        }
    }
}

/// Compare two secrets in time independent of where they differ.
fn ct_eq(given: &str, expected: &str) -> bool {
    auth::constant_time_eq(given.as_bytes(), expected.as_bytes())
}

/// The `token` query parameter of a request URI (the first one with a value; the key is
/// compared undecoded).
fn query_token(uri: &Uri) -> Option<String> {
    url_query::raw_pieces(uri.query()?).find_map(|piece| match url_query::key_value(piece) {
        ("token", Some(value)) => Some(url_query::percent_decode(value)),
        _ => None,
    })
}

/// Whether a browser `Origin` may connect.
pub fn origin_allowed(origin: &str, allowed: &[String]) -> bool {
    let o = origin.trim().to_ascii_lowercase();
    if allowed
        .iter()
        .any(|a| a == "*" || a.to_ascii_lowercase() == o)
    {
        return true;
    }
    let Some(rest) = o
        .strip_prefix("http://")
        .or_else(|| o.strip_prefix("https://"))
    else {
        return false;
    };
    let host = if let Some(v6) = rest.strip_prefix('[') {
        match v6.split_once(']') {
            Some((h, tail)) if tail.is_empty() || tail.starts_with(':') => h,
            _ => return false,
        }
    } else {
        rest.split(':').next().unwrap_or("")
    };
    if rest.contains('/') {
        return false;
    }
    host == "localhost"
        || host == "::1"
        || host
            .parse::<std::net::Ipv4Addr>()
            .is_ok_and(|ip| ip.is_loopback())
}

fn http_error(code: StatusCode, msg: &str) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(msg.to_string()));
    *r.status_mut() = code;
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origins() {
        let none: Vec<String> = vec![];
        for ok in [
            "http://localhost:8080",
            "http://localhost",
            "https://127.0.0.1:3000",
            "http://127.8.0.1",
            "http://[::1]:9000",
        ] {
            assert!(origin_allowed(ok, &none), "{ok}");
        }
        for bad in [
            "http://evil.com",
            "http://localhost.evil.com",
            "null",
            "file://",
            "http://127.0.0.1.evil.com",
            "http://[::1].evil.com",
            "ws://localhost",
            "http://localhost/x",
        ] {
            assert!(!origin_allowed(bad, &none), "{bad}");
        }
        assert!(origin_allowed(
            "https://app.example.org",
            &["https://app.example.org".into()]
        ));
        assert!(origin_allowed("http://anything", &["*".into()]));
    }

    #[test]
    fn tokens() {
        assert!(ct_eq("abc", "abc"));
        assert!(!ct_eq("abc", "abd"));
        assert!(!ct_eq("abc", "abcd"));
        let uri: Uri = "/?a=1&token=s%20e%2Bcret".parse().unwrap();
        assert_eq!(query_token(&uri).as_deref(), Some("s e+cret"));
        let uri: Uri = "/x".parse().unwrap();
        assert_eq!(query_token(&uri), None);
        assert_eq!(url_query::percent_decode("%zz%4"), "%zz%4");
    }

    #[test]
    fn query_token_keeps_its_rules() {
        // A bare `token` (no `=`) is not a token; the first `token=` wins; the key is not
        // decoded; a second `?` is part of the first key.
        for (uri, want) in [
            ("/?token", None),
            ("/?token&token=b", Some("b")),
            ("/?token=a&token=b", Some("a")),
            ("/?%74oken=a", None),
            ("/??token=a", None),
            ("/?token=", Some("")),
        ] {
            let uri: Uri = uri.parse().unwrap();
            assert_eq!(query_token(&uri).as_deref(), want, "{uri}");
        }
    }
}
