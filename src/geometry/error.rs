//! Typed errors for everything that turns outside numbers into geometry.

use thiserror::Error;

/// Why an input could not be turned into a rotation, an axis or a mapping case.
///
/// Every constructor that takes numbers from outside (JSON, a websocket, a UI field)
/// returns this instead of panicking, so that a caller can report the problem and go on.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// A component was NaN or infinite.
    #[error("{what} has a non-finite component: {values:?}")]
    NonFinite {
        /// Which input (e.g. "r_m", "kappa").
        what: &'static str,
        /// The offending values, for the message.
        values: Vec<f64>,
    },
    /// All four quaternion components were zero.
    #[error("{what} is the zero quaternion, which is no rotation")]
    ZeroQuaternion {
        /// Which input.
        what: &'static str,
    },
    /// The quaternion's norm was too far from 1 to be a sloppy unit quaternion.
    #[error(
        "{what} has norm {norm} (off 1 by more than {tolerance}); send a unit quaternion [w, x, y, z]"
    )]
    NotUnit {
        /// Which input.
        what: &'static str,
        /// Its Euclidean norm.
        norm: f64,
        /// The accepted deviation from 1.
        tolerance: f64,
    },
    /// The missing-DoF axis κ was the zero vector.
    #[error("{what} is the zero vector, so it has no direction")]
    ZeroAxis {
        /// Which input.
        what: &'static str,
    },
    /// An array had the wrong number of components.
    #[error("{what} must have {expected} components, got {got}")]
    WrongLength {
        /// Which input.
        what: &'static str,
        /// How many were expected.
        expected: usize,
        /// How many were given.
        got: usize,
    },
}
