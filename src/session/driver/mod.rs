//! The session driver: a [`Session`] run at its control rate (1 kHz by default) in
//! *simulated* time, decoupled from the frame rate.
//!
//! Each frame the caller hands over the wall-clock time since the last frame; the driver
//! adds `wall_dt_s × speed` to an accumulator and takes as many fixed control periods as
//! fit ([`Sim::advance`]). The number of steps per frame is capped
//! ([`Sim::max_steps_per_frame`]): a slow frame then drops simulated time instead of
//! asking for ever more steps on the next frame (no spiral), and [`Sim::dropped`] says
//! how much was dropped. Pausing is not stepping; [`Sim::single_step`] takes one period.
//!
//! The master is either *manual* (a pose set by the user, held between updates) or a
//! *script* (the paper's Section VI operators, [`crate::session::script`]), played,
//! paused and sought. Step k happens at t = k·dt whatever the frame timing, and a script
//! sample is a pure function of t, so [`Sim::seek`] (reset + replay from 0) reproduces
//! exactly the state that playing to t gives.
//!
//! Pure logic: no UI, no clock, no I/O.

mod choice;
mod summary;

use nalgebra::Vector3;

pub use choice::ScriptChoice;
pub use summary::LaneSummary;
use summary::Tee;

use crate::geometry::{EpdmAxis, Method, Rot};
use crate::robot::Joints;
use crate::session::script::Script;
use crate::session::{
    KappaMode, MasterSample, Session, SessionConfig, SessionError, StepRecord, StepSink,
};

/// Default cap on control steps per frame: 250 ms of simulated time, enough for 4× speed
/// at 16 fps.
pub const DEFAULT_MAX_STEPS_PER_FRAME: usize = 250;

/// Slowest and fastest simulation speed (simulated seconds per wall second).
pub const SPEED_RANGE: (f64, f64) = (0.01, 10.0);

/// The methods of the side-by-side comparison (Section VI-C's three).
pub const SIDE_BY_SIDE: [Method; 3] = [Method::Iom, Method::Dmm, Method::Epdm(EpdmAxis::X)];

/// Where the master input comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// A held pose, set by the user ([`Sim::set_master_world`]).
    Manual,
    /// A scripted operator.
    Script(ScriptChoice),
}

/// The session driver (see the module docs).
#[derive(Debug, Clone)]
pub struct Sim {
    session: Session,
    methods: Vec<Method>,
    config: SessionConfig,
    drive: Drive,
    /// Steps taken since the last reset/seek: step k is at t = k·dt.
    step: u64,
    /// Simulated time owed to the next [`Sim::advance`], s.
    acc_s: f64,
    dropped_s: f64,
    /// No stepping in [`Sim::advance`] while set.
    pub paused: bool,
    speed: f64,
    /// Cap on steps per [`Sim::advance`].
    pub max_steps_per_frame: usize,
    /// The raw manual master reading, position (master base frame, m) ...
    master_raw_p: Vector3<f64>,
    /// ... and orientation.
    master_raw_r: Rot,
    /// Where [`Sim::reset`] puts the slaves in manual mode.
    pub home: Joints,
    /// Lane shown in the single views and moved by the gizmo.
    selected: usize,
    summaries: Vec<LaneSummary>,
}

impl Sim {
    /// A manual-mode simulation with one lane per method, slaves at the model's home
    /// ([`crate::robot::RobotModel::home`]), the master resting at the slave's home pose, running (not
    /// paused) at speed 1.
    pub fn new(config: SessionConfig, methods: &[Method]) -> Result<Self, SessionError> {
        let home = config.model.home();
        let session = Session::new(config.clone(), methods, home)?;
        let pose = config.model.fk(&home)?;
        Ok(Self {
            session,
            methods: methods.to_vec(),
            config,
            drive: Drive::Manual,
            step: 0,
            acc_s: 0.0,
            dropped_s: 0.0,
            paused: false,
            speed: 1.0,
            max_steps_per_frame: DEFAULT_MAX_STEPS_PER_FRAME,
            master_raw_p: pose.p,
            master_raw_r: pose.r,
            home,
            selected: 0,
            summaries: vec![LaneSummary::default(); methods.len()],
        })
    }

    /// The session (lanes, their joints and last records).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The methods, one per lane.
    pub fn methods(&self) -> &[Method] {
        &self.methods
    }

    /// The configuration given to [`Sim::new`] / [`Sim::set_config`] (a script may
    /// override its κ mode, see [`Sim::set_drive`]).
    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    /// Control period, s.
    pub fn dt_s(&self) -> f64 {
        self.config.controller.dt
    }

    /// Simulated time of the next step, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt_s()
    }

    /// Steps since the last reset/seek.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Simulated time dropped by the per-frame cap since the last reset, s.
    pub fn dropped(&self) -> f64 {
        self.dropped_s
    }

    /// Simulation speed (simulated s per wall s).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Set the speed, clamped into [`SPEED_RANGE`] (non-finite values are ignored).
    pub fn set_speed(&mut self, speed: f64) {
        if speed.is_finite() {
            self.speed = speed.clamp(SPEED_RANGE.0, SPEED_RANGE.1);
        }
    }

    /// The master's source.
    pub fn drive(&self) -> Drive {
        self.drive
    }

    /// Per-lane summaries, in lane order.
    pub fn summaries(&self) -> &[LaneSummary] {
        &self.summaries
    }

    /// The selected lane.
    pub fn selected(&self) -> usize {
        self.selected
    }

    /// Select a lane (out-of-range indices are clamped).
    pub fn select(&mut self, lane: usize) {
        self.selected = lane.min(self.methods.len().saturating_sub(1));
    }

    /// The selected lane's last record.
    pub fn last(&self) -> Option<&StepRecord> {
        self.session
            .lanes()
            .get(self.selected)
            .and_then(|lane| lane.last())
    }

    /// The script being played, if any.
    pub fn script(&self) -> Option<Script> {
        match self.drive {
            Drive::Manual => None,
            Drive::Script(choice) => Some(choice.script()),
        }
    }

    /// `true` when a script has reached its end (nothing more to step).
    pub fn finished(&self) -> bool {
        self.script()
            .is_some_and(|script| self.step as usize >= script.steps(self.dt_s()))
    }

    /// The raw master reading used in manual mode (master base frame).
    pub fn master_raw(&self) -> (Vector3<f64>, Rot) {
        (self.master_raw_p, self.master_raw_r)
    }

    /// The master after eq 30 for the selected lane (the pose drawn next to the slave and
    /// moved by the user), in the slave's base frame. Before the first step the offsets
    /// are the identity.
    pub fn master_world(&self) -> (Vector3<f64>, Rot) {
        let (p_raw, r_raw) = match self.script() {
            Some(script) => {
                let sample = script.sample(self.time());
                (sample.p, sample.r)
            }
            None => (self.master_raw_p, self.master_raw_r),
        };
        match self.session.lanes().get(self.selected) {
            Some(lane) => lane.bias().apply(&p_raw, &r_raw),
            None => (p_raw, r_raw),
        }
    }

    /// Move the manual master so that its eq 30 image for the selected lane is (p, r)
    /// (slave base frame). Non-finite input is ignored. Has no effect while a script
    /// drives the master.
    pub fn set_master_world(&mut self, p: Vector3<f64>, r: Rot) {
        if !(p.iter().all(|x| x.is_finite()) && r.coords.iter().all(|x| x.is_finite())) {
            return;
        }
        if self.script().is_some() {
            return;
        }
        let bias = self
            .session
            .lanes()
            .get(self.selected)
            .map(|lane| *lane.bias())
            .unwrap_or_default();
        let (p_raw, r_raw) = bias.raw_from_compensated(&p, &r);
        self.master_raw_p = p_raw;
        self.master_raw_r = Rot::new_normalize(r_raw.into_inner());
    }

    /// Set the raw manual master reading directly (master base frame).
    pub fn set_master_raw(&mut self, p: Vector3<f64>, r: Rot) {
        if p.iter().all(|x| x.is_finite()) && r.coords.iter().all(|x| x.is_finite()) {
            self.master_raw_p = p;
            self.master_raw_r = r;
        }
    }

    fn sample(&self) -> MasterSample {
        let t = self.time();
        match self.script() {
            Some(script) => script.sample(t),
            None => MasterSample {
                t,
                p: self.master_raw_p,
                r: self.master_raw_r,
            },
        }
    }

    fn step_into<S: StepSink>(&mut self, sink: &mut S) -> bool {
        if self.finished() {
            return false;
        }
        let sample = self.sample();
        let mut tee = Tee {
            summaries: &mut self.summaries,
            inner: sink,
        };
        // Samples are finite by construction (set_master_* refuse the rest).
        if self.session.step_with(&sample, &mut tee).is_err() {
            return false;
        }
        self.step += 1;
        true
    }

    /// Advance by `wall_dt_s` seconds of wall time (× speed), in whole control periods,
    /// at most [`Sim::max_steps_per_frame`]; records go to `sink`. Returns the steps
    /// taken. Nothing happens while paused; a negative or non-finite `wall_dt_s` counts
    /// as 0. A script pauses itself at its end.
    pub fn advance<S: StepSink>(&mut self, wall_dt_s: f64, sink: &mut S) -> usize {
        if self.paused {
            return 0;
        }
        let wall_dt_s = if wall_dt_s.is_finite() {
            wall_dt_s.max(0.0)
        } else {
            0.0
        };
        let dt_s = self.dt_s();
        self.acc_s += wall_dt_s * self.speed;
        // A hair of slack so that 1 ms of accumulated time is one step despite rounding.
        let want = ((self.acc_s + 1e-9 * dt_s) / dt_s).floor().max(0.0) as usize;
        let allowed = want.min(self.max_steps_per_frame);
        let mut taken = 0;
        for _ in 0..allowed {
            if !self.step_into(sink) {
                break;
            }
            taken += 1;
        }
        self.acc_s -= want as f64 * dt_s;
        if want > allowed {
            self.dropped_s += (want - allowed) as f64 * dt_s;
        }
        self.acc_s = self.acc_s.max(0.0);
        if self.finished() {
            self.paused = true;
            self.acc_s = 0.0;
        }
        taken
    }

    /// One control period now (paused or not); `false` at the end of a script.
    pub fn single_step<S: StepSink>(&mut self, sink: &mut S) -> bool {
        self.step_into(sink)
    }

    /// Re-capture the offsets of eq 30 on the next step (the master's current pose maps
    /// to each slave's current pose).
    pub fn reclutch(&mut self) {
        self.session.reclutch();
    }

    /// Place every slave at `q` (joint sliders; clamped into the limits) and re-clutch,
    /// so that the master's current pose maps to the new slave pose.
    pub fn set_joints(&mut self, q: Joints) -> Result<(), SessionError> {
        for lane in 0..self.methods.len() {
            self.session.set_joints(lane, q)?;
        }
        self.session.reclutch();
        Ok(())
    }

    /// Switch the master source. A script starts from its beginning (reset to its q0,
    /// paused: press play); switching to manual keeps the slaves where they are and
    /// holds the master at the script's last raw sample, re-clutched.
    pub fn set_drive(&mut self, drive: Drive) {
        if drive == self.drive {
            return;
        }
        let last = self.sample();
        self.drive = drive;
        match drive {
            Drive::Manual => {
                self.session.set_kappa_mode(self.config.kappa);
                self.master_raw_p = last.p;
                self.master_raw_r = last.r;
                self.session.reclutch();
            }
            Drive::Script(choice) => {
                self.session.set_kappa_mode(self.script_kappa(choice));
                self.paused = true;
                self.restart();
            }
        }
    }

    fn script_kappa(&self, choice: ScriptChoice) -> KappaMode {
        script_kappa(&self.config, choice)
    }

    fn restart(&mut self) {
        let q0 = match self.script() {
            Some(script) => script.q0_for(&self.config.model),
            None => self.home,
        };
        // q0 is finite (a constant or clamped slider values), so reset cannot fail.
        let _ = self.session.reset(q0);
        self.step = 0;
        self.acc_s = 0.0;
        self.dropped_s = 0.0;
        for summary in &mut self.summaries {
            *summary = LaneSummary::default();
        }
    }

    /// Back to t = 0: slaves at the script's q0 (manual: [`Sim::home`]), records and
    /// summaries forgotten, clutch on the next step. In manual mode the master returns
    /// to the home slave pose too.
    pub fn reset(&mut self) {
        self.restart();
        if self.script().is_none() {
            // The home passed Session::new's kinematics, so its pose exists.
            if let Ok(pose) = self.config.model.fk(&self.home) {
                self.master_raw_p = pose.p;
                self.master_raw_r = pose.r;
            }
        }
    }

    /// Seek a script to `t_s` (clamped to [0, duration]): reset, then replay every step
    /// before it into `sink` (the caller clears its sink first). The state is exactly the
    /// one playing to `t_s` gives. Keeps the paused flag. In manual mode there is no
    /// timeline: nothing happens.
    pub fn seek<S: StepSink>(&mut self, t_s: f64, sink: &mut S) {
        let Some(script) = self.script() else {
            return;
        };
        let dt_s = self.dt_s();
        let t_s = if t_s.is_finite() {
            t_s.clamp(0.0, script.duration())
        } else {
            0.0
        };
        self.restart();
        let steps = ((t_s / dt_s) + 1e-9).floor() as usize;
        for _ in 0..steps.min(script.steps(dt_s)) {
            if !self.step_into(sink) {
                break;
            }
        }
    }

    /// Rebuild the session with a new configuration and lane set. Slaves keep their
    /// joints where possible (a lane whose method existed before keeps that lane's q, a
    /// new method starts from the selected lane's q), then re-clutch. Time and the
    /// script position are kept; the summaries restart. A different arm
    /// ([`crate::robot::RobotModel::same_arm`]) starts over instead: every slave at its home, the
    /// master at the home pose, t = 0.
    pub fn set_config(
        &mut self,
        config: SessionConfig,
        methods: &[Method],
    ) -> Result<(), SessionError> {
        if !config.model.same_arm(&self.config.model) {
            let mut fresh = Sim::new(config, methods)?;
            if let Drive::Script(choice) = self.drive {
                fresh.set_drive(Drive::Script(choice));
            }
            fresh.paused = self.paused;
            fresh.speed = self.speed;
            fresh.max_steps_per_frame = self.max_steps_per_frame;
            *self = fresh;
            return Ok(());
        }
        let fallback = self
            .session
            .lanes()
            .get(self.selected)
            .map(|lane| lane.joints())
            .unwrap_or(self.home);
        let mut session = Session::new(config.clone(), methods, fallback)?;
        for (index, method) in methods.iter().enumerate() {
            if let Some(old) = self.session.lanes().iter().find(|l| l.method() == *method) {
                session.set_joints(index, old.joints())?;
            }
        }
        if let Drive::Script(choice) = self.drive {
            session.set_kappa_mode(script_kappa(&config, choice));
        }
        let selected_method = self.methods.get(self.selected).copied();
        self.session = session;
        self.methods = methods.to_vec();
        self.config = config;
        self.selected = selected_method
            .and_then(|m| methods.iter().position(|x| *x == m))
            .unwrap_or(0);
        self.summaries = vec![LaneSummary::default(); methods.len()];
        Ok(())
    }

    /// Distance of each joint of lane `lane` from its nearer limit, rad (`None` for an
    /// unknown lane).
    pub fn limit_margins(&self, lane: usize) -> Option<Joints> {
        let q = self.session.lanes().get(lane)?.joints();
        Some(self.config.model.limit_margin(&q))
    }
}

/// The κ a script runs with: the figure's ([`ScriptChoice::kappa_mode`]: Section VI-B
/// fixes κ = x for the Teleop-Man) on the Teleop-Man; another arm keeps the configured κ,
/// since x is not its missing direction.
fn script_kappa(config: &SessionConfig, choice: ScriptChoice) -> KappaMode {
    if config.model.teleop_man().is_some() {
        choice.kappa_mode()
    } else {
        config.kappa
    }
}

#[cfg(test)]
mod tests;
