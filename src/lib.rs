//! iom-viz: a visualiser, tuning app and real-time mapping node for Incomplete
//! Orientation Mapping (IOM, Li et al., IEEE RA-L 2020).
//!
//! The core is pure and platform-free: [`geometry`] (the mapping methods), [`robot`] (the
//! simulated Teleop-Man and its controller), [`session`] (the engine that runs them per
//! master sample) and [`experiment`] (the paper's Section VI runs; its figures need the
//! `cli` feature). The command line, the rosbridge mapping node and the app are shells
//! around it, and nothing in the core depends on them.
#![warn(missing_docs)]

#[cfg(feature = "app")]
pub mod app;
#[cfg(feature = "cli")]
pub mod cli;
pub mod experiment;
#[cfg(feature = "mcap-native")]
pub mod formats;
pub mod geometry;
pub mod net;
pub mod recording;
#[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
pub mod rerun_log;
pub mod robot;
pub mod session;
pub mod url_query;
