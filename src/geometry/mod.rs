//! The IOM geometry core: SO(3) in the angle-axis ball, geodesics, the curve of the
//! missing DoF, the foot of perpendicular and perpendicular curve, and the mappings.
//!
//! [`batch`] maps whole slices four cases at a time (SIMD lanes, with the arctangent of
//! [`fastmath`]) to the scalar path's results within a few ulps.
//!
//! Pure: no I/O, no threads, no allocation on the mapping path; builds for
//! `wasm32-unknown-unknown`. Equation numbers refer to Li et al., "Incomplete Orientation
//! Mapping for Teleoperation with One DoF Master-Slave Asymmetry", IEEE RA-L 2020.

pub mod batch;
pub mod brute;
pub mod curve;
pub mod error;
pub mod fastmath;
pub mod fop;
pub mod mapping;
pub mod so3;

pub use batch::{BatchLengthError, IomCommand, fop_twist_batch, iom_batch, map_batch};
pub use error::GeometryError;
pub use fop::{Degeneracy, Fop, FopMethod, FopOptions};
pub use mapping::{BiasCompensation, EpdmAxis, MapInput, MapOutput, Mapper, Method};
pub use so3::{Axis, Rot, RotVec};
