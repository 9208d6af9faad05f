//! Proptest strategies shared by the geometry tests.
#![allow(dead_code)]

use iom_viz::geometry::{Axis, Rot};
use nalgebra::{Quaternion, Unit, Vector3};
use proptest::prelude::*;

/// Rotations from uniform quaternion components: coverage of S³, both signs of w
/// included (not a uniform distribution, which the tests do not need).
pub fn rot() -> impl Strategy<Value = Rot> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("non-degenerate quaternion", |(w, x, y, z)| {
            w * w + x * x + y * y + z * z > 1e-3
        })
        .prop_map(|(w, x, y, z)| Rot::from_quaternion(Quaternion::new(w, x, y, z)))
}

/// Unit axes of any direction.
pub fn axis() -> impl Strategy<Value = Axis> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 1e-3)
        .prop_map(|(x, y, z)| Unit::new_normalize(Vector3::new(x, y, z)))
}
