//! Authentication of rosbridge's `auth` op: this node's plain shared token, and rosauth's
//! MAC scheme as rosbridge_server checks it (the `authenticate` service of the `rosauth`
//! package), so roslibpy's and roslibjs's `authenticate()` work unchanged.
//!
//! rosauth: mac = hex(sha512(secret ‖ client ‖ dest ‖ rand ‖ t.sec ‖ level ‖ end.sec)),
//! accepted when |t − now| is under a tolerance (5 s in rosauth) and `end` is in the
//! future. The secret is this node's token. The scheme has no nonce store, so a MAC can
//! be replayed within the tolerance: as in rosbridge, use TLS in front when that matters.

use sha2::{Digest, Sha512};

use super::protocol::MacAuth;

/// rosauth's default tolerance between the request's `t` and the server's clock, s.
pub const MAC_TIME_TOLERANCE_S: f64 = 5.0;

/// The MAC a client with `secret` sends for these fields (lowercase hex).
pub fn rosauth_mac(secret: &str, request: &MacAuth) -> String {
    let mut h = Sha512::new();
    h.update(secret.as_bytes());
    h.update(request.client.as_bytes());
    h.update(request.dest.as_bytes());
    h.update(request.rand.as_bytes());
    h.update(request.t.to_string().as_bytes());
    h.update(request.level.as_bytes());
    h.update(request.end.to_string().as_bytes());
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Why a MAC was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MacError {
    /// `t` too far from the server's clock.
    #[error("auth.t is more than {MAC_TIME_TOLERANCE_S} s away from the server's clock")]
    Time,
    /// `end` already passed.
    #[error("auth.end is in the past")]
    Expired,
    /// The digest does not match.
    #[error("wrong MAC")]
    Mismatch,
}

/// Check a rosauth request against `secret` at `now` (s since the Unix epoch).
pub fn check_mac(secret: &str, request: &MacAuth, now: f64) -> Result<(), MacError> {
    if (request.t as f64 - now).abs() >= MAC_TIME_TOLERANCE_S {
        return Err(MacError::Time);
    }
    if (request.end as f64) <= now {
        return Err(MacError::Expired);
    }
    let want = rosauth_mac(secret, request);
    if constant_time_eq(request.mac.to_ascii_lowercase().as_bytes(), want.as_bytes()) {
        Ok(())
    } else {
        Err(MacError::Mismatch)
    }
}

/// Equality whose time does not depend on where the inputs differ (only on their length).
pub fn constant_time_eq(left: &[u8], right: &[u8]) -> bool {
    if left.len() != right.len() {
        return false;
    }
    left.iter()
        .zip(right)
        .fold(0u8, |acc, (x, y)| acc | (x ^ y))
        == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn req(mac: &str) -> MacAuth {
        MacAuth {
            mac: mac.into(),
            client: "client-1".into(),
            dest: "node".into(),
            rand: "r4nd".into(),
            t: 1_700_000_000,
            level: "admin".into(),
            end: 1_700_003_600,
        }
    }

    /// Digest computed independently with Python's hashlib:
    /// sha512("s3cret" "client-1" "node" "r4nd" "1700000000" "admin" "1700003600").
    const PY: &str = "4b2516c654ef1af1758eb81ab2fe735ed246837620688a6f42ba9b12fa75361470830089df232c16d5950c1751af260301cbb3930a258ccd94e58daa19ee1249";

    #[test]
    fn mac_matches_an_independent_sha512() {
        assert_eq!(rosauth_mac("s3cret", &req("")), PY);
    }

    #[test]
    fn check_accepts_and_refuses() {
        let now = 1_700_000_002.0;
        assert_eq!(check_mac("s3cret", &req(PY), now), Ok(()));
        assert_eq!(
            check_mac("s3cret", &req(&PY.to_uppercase()), now),
            Ok(()),
            "hex case does not matter"
        );
        assert_eq!(check_mac("other", &req(PY), now), Err(MacError::Mismatch));
        let mut bad = req(PY);
        bad.level = "user".into();
        assert_eq!(check_mac("s3cret", &bad, now), Err(MacError::Mismatch));
        assert_eq!(
            check_mac("s3cret", &req(PY), 1_700_000_006.0),
            Err(MacError::Time)
        );
        assert_eq!(
            check_mac("s3cret", &req(PY), 1_699_999_994.0),
            Err(MacError::Time)
        );
        let mut late = req(PY);
        late.end = 1_700_000_001;
        assert_eq!(check_mac("s3cret", &late, now), Err(MacError::Expired));
    }
}
