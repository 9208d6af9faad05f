//! Which of the paper's scripted operators the driver plays.

use nalgebra::Vector3;

use crate::geometry::Axis;
use crate::robot::Configuration;
use crate::session::KappaMode;
use crate::session::script::{self, Script};

/// Which of the paper's scripted operators to play.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScriptChoice {
    /// Figs. 6 and 7: free motion from home, κ fixed to x (Section VI-B).
    FreeMotion,
    /// Fig. 9: the rotation script in one of Fig. 8's configurations, κ from q5.
    Rotations(Configuration),
}

impl ScriptChoice {
    /// All four, in the order of the figures.
    pub const ALL: [ScriptChoice; 4] = [
        ScriptChoice::FreeMotion,
        ScriptChoice::Rotations(Configuration::One),
        ScriptChoice::Rotations(Configuration::Two),
        ScriptChoice::Rotations(Configuration::Three),
    ];

    /// The script.
    pub fn script(self) -> Script {
        match self {
            ScriptChoice::FreeMotion => script::free_motion(),
            ScriptChoice::Rotations(config) => script::rotations(config),
        }
    }

    /// Where κ comes from in the paper's run of this script: x for Figs. 6/7 (the operator
    /// keeps q5 near 0), eq 27 for Fig. 9.
    pub fn kappa_mode(self) -> KappaMode {
        match self {
            ScriptChoice::FreeMotion => KappaMode::Fixed(Axis::new_unchecked(Vector3::x())),
            ScriptChoice::Rotations(_) => KappaMode::FromJoints,
        }
    }

    /// A label for pickers.
    pub fn label(self) -> &'static str {
        match self {
            ScriptChoice::FreeMotion => "fig6/7: free motion (κ = x)",
            ScriptChoice::Rotations(Configuration::One) => "fig9: rotations, configuration 1",
            ScriptChoice::Rotations(Configuration::Two) => "fig9: rotations, configuration 2",
            ScriptChoice::Rotations(Configuration::Three) => "fig9: rotations, configuration 3",
        }
    }
}
