//! What of robot mode persists between runs, like the geometry settings: whether the app
//! was in robot mode, the script (or manual drive), the lane choice, the speed and the
//! camera. The lanes' tuning itself persists with the tuning.

use serde::{Deserialize, Serialize};

use super::RobotMode;
use crate::geometry::Method;
use crate::robot::Configuration;
use crate::session::driver::{Drive, SPEED_RANGE, ScriptChoice};

/// Storage key of the persisted [`RobotSettings`].
pub const STORAGE_KEY: &str = "iom-viz/robot";

/// The persisted robot-mode state (names, not indices, so that a reordered list keeps it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSettings {
    /// The app was in robot mode.
    pub robot_mode: bool,
    /// `manual`, `free_motion`, `rotations_1`, `rotations_2` or `rotations_3`.
    pub drive: String,
    /// The single lane's method ([`Method::name`]).
    pub method: String,
    /// IOM, DMM and EPDM-x side by side.
    pub side_by_side: bool,
    /// Simulation speed (× real time).
    pub speed: f64,
    /// The robot camera: yaw, pitch (rad), distance, target x, y, z.
    pub camera: [f32; 6],
}

fn drive_name(d: Drive) -> &'static str {
    match d {
        Drive::Manual => "manual",
        Drive::Script(ScriptChoice::FreeMotion) => "free_motion",
        Drive::Script(ScriptChoice::Rotations(Configuration::One)) => "rotations_1",
        Drive::Script(ScriptChoice::Rotations(Configuration::Two)) => "rotations_2",
        Drive::Script(ScriptChoice::Rotations(Configuration::Three)) => "rotations_3",
    }
}

fn drive_of(name: &str) -> Option<Drive> {
    std::iter::once(Drive::Manual)
        .chain(ScriptChoice::ALL.map(Drive::Script))
        .find(|d| drive_name(*d) == name)
}

impl RobotSettings {
    /// The settings of `robot` (`robot_mode`: whether the app shows it).
    pub fn of(robot: &RobotMode, robot_mode: bool) -> Self {
        let c = &robot.cam;
        Self {
            robot_mode,
            drive: drive_name(robot.sim.drive()).into(),
            method: robot.method.name().into(),
            side_by_side: robot.side_by_side,
            speed: robot.sim.speed(),
            camera: [
                c.yaw,
                c.pitch,
                c.distance,
                c.target[0],
                c.target[1],
                c.target[2],
            ],
        }
    }

    /// As stored.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Read and check stored settings: every name known, every number finite and in range.
    pub fn from_json(s: &str) -> Result<Self, String> {
        let st: RobotSettings = serde_json::from_str(s)
            .map_err(|e| format!("stored robot settings unreadable: {e}"))?;
        let bad = |what: &str| Err(format!("stored robot settings: {what}"));
        if drive_of(&st.drive).is_none() {
            return bad(&format!("unknown drive {:?}", st.drive));
        }
        if st.method.parse::<Method>().is_err() {
            return bad(&format!("unknown method {:?}", st.method));
        }
        if !(st.speed.is_finite() && (SPEED_RANGE.0..=SPEED_RANGE.1).contains(&st.speed)) {
            return bad(&format!("speed {} outside {SPEED_RANGE:?}", st.speed));
        }
        let [yaw, pitch, distance, ..] = st.camera;
        if !st.camera.iter().all(|v| v.is_finite()) || distance <= 0.0 || pitch.abs() > 1.55 {
            return bad(&format!("camera {:?} (yaw {yaw})", st.camera));
        }
        Ok(st)
    }

    /// The drive, method and lane choice (valid after [`RobotSettings::from_json`]).
    pub fn drive(&self) -> Drive {
        drive_of(&self.drive).unwrap_or(Drive::Manual)
    }

    /// The single lane's method.
    pub fn method(&self) -> Method {
        self.method.parse().unwrap_or(Method::Iom)
    }

    /// Put the speed and the camera into `robot` (the drive and the lanes go through the
    /// app, which keeps the tuning in step).
    pub fn apply_view(&self, robot: &mut RobotMode) {
        robot.sim.set_speed(self.speed);
        let [yaw, pitch, distance, x, y, z] = self.camera;
        robot.cam.yaw = yaw;
        robot.cam.pitch = pitch;
        robot.cam.distance = distance;
        robot.cam.target = [x, y, z];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_refusals() {
        let mut robot = RobotMode::default();
        robot
            .sim
            .set_drive(Drive::Script(ScriptChoice::Rotations(Configuration::Two)));
        robot.side_by_side = true;
        robot.cam.yaw = 1.25;
        let s = RobotSettings::of(&robot, true);
        let back = RobotSettings::from_json(&s.to_json()).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.drive(), robot.sim.drive());
        for (json, what) in [
            (
                s.to_json().replace("rotations_2", "rotations_9"),
                "unknown drive",
            ),
            (s.to_json().replace("\"iom\"", "\"nope\""), "unknown method"),
            (
                s.to_json().replace("\"speed\":1.0", "\"speed\":99.0"),
                "speed",
            ),
            ("{}".to_string(), "unreadable"),
            ("not json".to_string(), "unreadable"),
        ] {
            let e = RobotSettings::from_json(&json).unwrap_err();
            assert!(e.contains(what), "{json}: {e}");
        }
    }
}
