//! iom-viz: a visualiser, tuning app and real-time mapping node for Incomplete
//! Orientation Mapping (IOM, Li et al., IEEE RA-L 2020).
//!
//! The core ([`geometry`]) is pure and platform-free; the command line and, later, the
//! app and the network node are shells around it.
#![warn(missing_docs)]

#[cfg(feature = "app")]
pub mod app;
#[cfg(feature = "cli")]
pub mod cli;
pub mod experiment;
pub mod geometry;
pub mod net;
pub mod robot;
pub mod session;
pub mod url_query;
