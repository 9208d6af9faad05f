//! The app's session engine driver: a [`Session`] run at its control rate (1 kHz by
//! default) in *simulated* time, decoupled from the frame rate.
//!
//! Each frame the caller hands over the wall-clock time since the last frame; the driver
//! adds `wall_dt × speed` to an accumulator and takes as many fixed control periods as fit
//! ([`Sim::advance`]). The number of steps per frame is capped
//! ([`Sim::max_steps_per_frame`]): a slow frame then drops simulated time instead of
//! asking for ever more steps on the next frame (no spiral), and [`Sim::dropped`] says
//! how much was dropped. Pausing is not stepping; [`Sim::single_step`] takes one period.
//!
//! The master is either *manual* (a pose set from the gizmo, held between updates) or a
//! *script* (the paper's Section VI operators, [`script`]), played, paused and sought.
//! Step k happens at t = k·dt whatever the frame timing, and a script sample is a pure
//! function of t, so [`Sim::seek`] (reset + replay from 0) reproduces exactly the state
//! that playing to t gives.
//!
//! Pure logic: no egui, no clock, no I/O (the UI lives in `robot_panel` and `robot_view`).

use nalgebra::Vector3;

use crate::geometry::{Axis, BiasCompensation, Method, Rot, so3};
use crate::robot::{Configuration, Joints, TeleopMan};
use crate::session::script::{self, Script};
use crate::session::{
    KappaMode, MasterSample, Session, SessionConfig, SessionError, StepRecord, StepSink,
};

/// Default cap on control steps per frame: 250 ms of simulated time, enough for 4× speed
/// at 16 fps.
pub const DEFAULT_MAX_STEPS_PER_FRAME: usize = 250;

/// Slowest and fastest simulation speed (simulated seconds per wall second).
pub const SPEED_RANGE: (f64, f64) = (0.01, 10.0);

/// The methods of the side-by-side comparison (Section VI-C's three).
pub const SIDE_BY_SIDE: [Method; 3] = [
    Method::Iom,
    Method::Dmm,
    Method::Epdm(crate::geometry::EpdmAxis::X),
];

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
            ScriptChoice::Rotations(c) => script::rotations(c),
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

/// Where the master input comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// A held pose, set by the user ([`Sim::set_master_world`]).
    Manual,
    /// A scripted operator.
    Script(ScriptChoice),
}

/// Per-lane statistics since the last reset/seek/reconfiguration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LaneSummary {
    /// Steps counted.
    pub steps: u64,
    /// ‖log(R_sᵀR_sd)‖ of the last step, rad.
    pub tracking_now: f64,
    /// Σ ‖log(R_sᵀR_sd)‖² (for the RMS).
    pub tracking_sq: f64,
    /// max ‖log(R_sᵀR_sd)‖, rad.
    pub tracking_max: f64,
    /// Angle between log(R_mᵀR_sd) and ±κ at the last step (`None`: nothing discarded).
    pub kappa_now: Option<f64>,
    /// The largest such angle over the steps where it is defined, rad.
    pub kappa_max: f64,
    /// Steps where it was defined (DMM never discards anything: 0).
    pub kappa_steps: u64,
}

impl LaneSummary {
    fn add(&mut self, r: &StepRecord) {
        let e = r.tracking_error();
        self.steps += 1;
        self.tracking_now = e;
        self.tracking_sq += e * e;
        self.tracking_max = self.tracking_max.max(e);
        self.kappa_now = r.kappa_misalignment();
        if let Some(a) = self.kappa_now {
            self.kappa_max = self.kappa_max.max(a);
            self.kappa_steps += 1;
        }
    }

    /// RMS of ‖log(R_sᵀR_sd)‖ over the steps counted (0 with none).
    pub fn tracking_rms(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            (self.tracking_sq / self.steps as f64).sqrt()
        }
    }
}

/// Forwards every record to the caller's sink and to the lane summaries.
struct Tee<'a, S> {
    summaries: &'a mut [LaneSummary],
    inner: &'a mut S,
}

impl<S: StepSink> StepSink for Tee<'_, S> {
    fn record(&mut self, lane: usize, record: &StepRecord) {
        if let Some(s) = self.summaries.get_mut(lane) {
            s.add(record);
        }
        self.inner.record(lane, record);
    }
}

/// The raw master reading whose eq 30 image under `bias` is (p, r): the inverse of
/// [`BiasCompensation::apply`], so that the gizmo can move the *compensated* master (the
/// ghost drawn next to the slave) while every lane receives the same raw reading.
pub fn raw_from_compensated(
    bias: &BiasCompensation,
    p: &Vector3<f64>,
    r: &Rot,
) -> (Vector3<f64>, Rot) {
    let o_inv = bias.o_r_m.inverse();
    let p_raw = o_inv * (p - (bias.p_s0 - bias.o_r_m * bias.p_m0));
    let c = (bias.o_r_m * bias.r_m0).inverse() * bias.r_s0;
    let r_raw = o_inv * (r * c.inverse());
    (p_raw, r_raw)
}

/// The session driver (see the module docs).
#[derive(Debug, Clone)]
pub struct Sim {
    session: Session,
    methods: Vec<Method>,
    config: SessionConfig,
    drive: Drive,
    /// Steps taken since the last reset/seek: step k is at t = k·dt.
    k: u64,
    acc: f64,
    dropped: f64,
    /// No stepping in [`Sim::advance`] while set.
    pub paused: bool,
    speed: f64,
    /// Cap on steps per [`Sim::advance`].
    pub max_steps_per_frame: usize,
    /// The raw manual master reading (master base frame).
    master_p: Vector3<f64>,
    master_r: Rot,
    /// Where [`Sim::reset`] puts the slaves in manual mode.
    pub home: Joints,
    /// Lane shown in the single views and moved by the gizmo.
    selected: usize,
    summaries: Vec<LaneSummary>,
}

impl Sim {
    /// A manual-mode simulation with one lane per method, slaves at `TeleopMan::HOME`,
    /// the master resting at the slave's home pose, running (not paused) at speed 1.
    pub fn new(config: SessionConfig, methods: &[Method]) -> Result<Self, SessionError> {
        let home = TeleopMan::HOME;
        let session = Session::new(config, methods, home)?;
        let pose = config.model.fk(&home);
        Ok(Self {
            session,
            methods: methods.to_vec(),
            config,
            drive: Drive::Manual,
            k: 0,
            acc: 0.0,
            dropped: 0.0,
            paused: false,
            speed: 1.0,
            max_steps_per_frame: DEFAULT_MAX_STEPS_PER_FRAME,
            master_p: pose.p,
            master_r: pose.r,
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
    pub fn dt(&self) -> f64 {
        self.config.controller.dt
    }

    /// Simulated time of the next step, s.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.dt()
    }

    /// Steps since the last reset/seek.
    pub fn steps(&self) -> u64 {
        self.k
    }

    /// Simulated time dropped by the per-frame cap since the last reset, s.
    pub fn dropped(&self) -> f64 {
        self.dropped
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
            .and_then(|l| l.last())
    }

    /// The script being played, if any.
    pub fn script(&self) -> Option<Script> {
        match self.drive {
            Drive::Manual => None,
            Drive::Script(c) => Some(c.script()),
        }
    }

    /// `true` when a script has reached its end (nothing more to step).
    pub fn finished(&self) -> bool {
        self.script()
            .is_some_and(|s| self.k as usize >= s.steps(self.dt()))
    }

    /// The raw master reading used in manual mode.
    pub fn master_raw(&self) -> (Vector3<f64>, Rot) {
        (self.master_p, self.master_r)
    }

    /// The master after eq 30 for the selected lane (the pose drawn next to the slave and
    /// moved by the gizmo). Before the first step the offsets are the identity.
    pub fn master_world(&self) -> (Vector3<f64>, Rot) {
        let (p, r) = match self.script() {
            Some(s) => {
                let m = s.sample(self.time());
                (m.p, m.r)
            }
            None => (self.master_p, self.master_r),
        };
        match self.session.lanes().get(self.selected) {
            Some(l) => l.bias().apply(&p, &r),
            None => (p, r),
        }
    }

    /// Move the manual master so that its eq 30 image for the selected lane is (p, r).
    /// Non-finite input is ignored. Has no effect while a script drives the master.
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
            .map(|l| *l.bias())
            .unwrap_or_default();
        let (rp, rr) = raw_from_compensated(&bias, &p, &r);
        self.master_p = rp;
        self.master_r = Rot::new_normalize(rr.into_inner());
    }

    /// Set the raw manual master reading directly (master base frame).
    pub fn set_master_raw(&mut self, p: Vector3<f64>, r: Rot) {
        if p.iter().all(|x| x.is_finite()) && r.coords.iter().all(|x| x.is_finite()) {
            self.master_p = p;
            self.master_r = r;
        }
    }

    fn sample(&self) -> MasterSample {
        let t = self.time();
        match self.script() {
            Some(s) => s.sample(t),
            None => MasterSample {
                t,
                p: self.master_p,
                r: self.master_r,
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
        self.k += 1;
        true
    }

    /// Advance by `wall_dt` seconds of wall time (× speed), in whole control periods,
    /// at most [`Sim::max_steps_per_frame`]; records go to `sink`. Returns the steps
    /// taken. Nothing happens while paused; a negative or non-finite `wall_dt` counts
    /// as 0. A script pauses itself at its end.
    pub fn advance<S: StepSink>(&mut self, wall_dt: f64, sink: &mut S) -> usize {
        if self.paused {
            return 0;
        }
        let wall_dt = if wall_dt.is_finite() {
            wall_dt.max(0.0)
        } else {
            0.0
        };
        let dt = self.dt();
        self.acc += wall_dt * self.speed;
        // A hair of slack so that 1 ms of accumulated time is one step despite rounding.
        let want = ((self.acc + 1e-9 * dt) / dt).floor().max(0.0) as usize;
        let n = want.min(self.max_steps_per_frame);
        let mut taken = 0;
        for _ in 0..n {
            if !self.step_into(sink) {
                break;
            }
            taken += 1;
        }
        self.acc -= want as f64 * dt;
        if want > n {
            self.dropped += (want - n) as f64 * dt;
        }
        self.acc = self.acc.max(0.0);
        if self.finished() {
            self.paused = true;
            self.acc = 0.0;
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
        for i in 0..self.methods.len() {
            self.session.set_joints(i, q)?;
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
                self.master_p = last.p;
                self.master_r = last.r;
                self.session.reclutch();
            }
            Drive::Script(c) => {
                self.session.set_kappa_mode(c.kappa_mode());
                self.paused = true;
                self.restart();
            }
        }
    }

    fn restart(&mut self) {
        let q0 = match self.script() {
            Some(s) => s.q0,
            None => self.home,
        };
        // q0 is finite (a constant or clamped slider values), so reset cannot fail.
        let _ = self.session.reset(q0);
        self.k = 0;
        self.acc = 0.0;
        self.dropped = 0.0;
        for s in &mut self.summaries {
            *s = LaneSummary::default();
        }
    }

    /// Back to t = 0: slaves at the script's q0 (manual: [`Sim::home`]), records and
    /// summaries forgotten, clutch on the next step. In manual mode the master returns
    /// to the home slave pose too.
    pub fn reset(&mut self) {
        self.restart();
        if self.script().is_none() {
            let pose = self.config.model.fk(&self.home);
            self.master_p = pose.p;
            self.master_r = pose.r;
        }
    }

    /// Seek a script to `t` (clamped to [0, duration]): reset, then replay every step
    /// before t into `sink` (the caller clears its sink first). The state is exactly the
    /// one playing to t gives. Keeps the paused flag. In manual mode there is no
    /// timeline: nothing happens.
    pub fn seek<S: StepSink>(&mut self, t: f64, sink: &mut S) {
        let Some(s) = self.script() else {
            return;
        };
        let dt = self.dt();
        let t = if t.is_finite() {
            t.clamp(0.0, s.duration())
        } else {
            0.0
        };
        self.restart();
        let n = ((t / dt) + 1e-9).floor() as usize;
        for _ in 0..n.min(s.steps(dt)) {
            if !self.step_into(sink) {
                break;
            }
        }
    }

    /// Rebuild the session with a new configuration and lane set. Slaves keep their
    /// joints where possible (a lane whose method existed before keeps that lane's q, a
    /// new method starts from the selected lane's q), then re-clutch. Time and the
    /// script position are kept; the summaries restart.
    pub fn set_config(
        &mut self,
        cfg: SessionConfig,
        methods: &[Method],
    ) -> Result<(), SessionError> {
        let fallback = self
            .session
            .lanes()
            .get(self.selected)
            .map(|l| l.joints())
            .unwrap_or(self.home);
        let mut session = Session::new(cfg, methods, fallback)?;
        for (i, m) in methods.iter().enumerate() {
            if let Some(old) = self.session.lanes().iter().find(|l| l.method() == *m) {
                session.set_joints(i, old.joints())?;
            }
        }
        if let Drive::Script(c) = self.drive {
            session.set_kappa_mode(c.kappa_mode());
        }
        let selected_method = self.methods.get(self.selected).copied();
        self.session = session;
        self.methods = methods.to_vec();
        self.config = cfg;
        self.selected = selected_method
            .and_then(|m| methods.iter().position(|x| *x == m))
            .unwrap_or(0);
        self.summaries = vec![LaneSummary::default(); methods.len()];
        Ok(())
    }

    /// Distance of each joint of lane `lane` from its nearer limit, rad (`None` for an
    /// unknown lane).
    pub fn limit_margins(&self, lane: usize) -> Option<Joints> {
        let l = self.session.lanes().get(lane)?;
        let m = &self.config.model;
        let q = l.joints();
        Some(q.zip_zip_map(&m.q_min, &m.q_max, |x, lo, hi| (x - lo).min(hi - x)))
    }
}

/// The misalignment (rad) between log(R_mᵀR_sd) and the line ±κ, or 0 when nothing was
/// discarded — what "R_sd lies on γ(θ) = R_m exp(θκ)" means numerically.
pub fn kappa_alignment(r_m: &Rot, r_sd: &Rot, kappa: &Axis) -> f64 {
    let e = so3::log(&so3::between(r_m, r_sd));
    if e.norm() <= 1e-6 {
        return 0.0;
    }
    e.cross(kappa).norm().atan2(e.dot(kappa).abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::Recording;

    fn sim(methods: &[Method]) -> Sim {
        Sim::new(SessionConfig::default(), methods).unwrap()
    }

    #[test]
    fn steps_follow_simulated_time_not_frames() {
        let mut s = sim(&[Method::Iom]);
        // 60 fps for one second at speed 1: 1000 steps, whatever the split per frame.
        let mut total = 0;
        for _ in 0..60 {
            total += s.advance(1.0 / 60.0, &mut ());
        }
        assert_eq!(total, 1000);
        assert_eq!(s.steps(), 1000);
        assert!((s.time() - 1.0).abs() < 1e-12);
        // An uneven frame rate gives the same count.
        let mut s2 = sim(&[Method::Iom]);
        let mut t2 = 0;
        for k in 0..100 {
            t2 += s2.advance(if k % 2 == 0 { 0.004 } else { 0.016 }, &mut ());
        }
        assert_eq!(t2, 1000);
    }

    #[test]
    fn speed_scales_the_steps_and_the_cap_stops_a_spiral() {
        let mut s = sim(&[Method::Iom]);
        s.set_speed(2.0);
        assert_eq!(s.advance(0.05, &mut ()), 100);
        s.set_speed(0.5);
        assert_eq!(s.advance(0.05, &mut ()), 25);
        s.set_speed(100.0);
        assert_eq!(s.speed(), SPEED_RANGE.1);
        s.set_speed(f64::NAN);
        assert_eq!(s.speed(), SPEED_RANGE.1);
        // A 2 s frame at speed 1 takes the cap and drops the rest; the next frame is
        // normal again.
        s.set_speed(1.0);
        assert_eq!(s.advance(2.0, &mut ()), DEFAULT_MAX_STEPS_PER_FRAME);
        assert!((s.dropped() - (2.0 - 0.25)).abs() < 1e-9, "{}", s.dropped());
        assert_eq!(s.advance(0.016, &mut ()), 16);
        assert_eq!(s.advance(-1.0, &mut ()), 0);
        assert_eq!(s.advance(f64::INFINITY, &mut ()), 0);
    }

    #[test]
    fn pause_and_single_step() {
        let mut s = sim(&[Method::Iom]);
        s.paused = true;
        assert_eq!(s.advance(0.1, &mut ()), 0);
        assert_eq!(s.steps(), 0);
        let mut n = 0;
        assert!(s.single_step(&mut |_: usize, _: &StepRecord| n += 1));
        assert_eq!(n, 1);
        assert_eq!(s.steps(), 1);
        // Time paused is not owed later.
        s.paused = false;
        assert_eq!(s.advance(0.003, &mut ()), 3);
    }

    #[test]
    fn seek_gives_the_state_playing_gives() {
        for choice in [
            ScriptChoice::FreeMotion,
            ScriptChoice::Rotations(Configuration::Three),
        ] {
            let mut a = sim(&SIDE_BY_SIDE);
            a.set_drive(Drive::Script(choice));
            a.paused = false;
            // Play 2.5 s in irregular frames.
            let frames: [f64; 4] = [0.013, 0.021, 0.008, 0.017];
            let mut i = 0;
            while a.time() < 2.5 - 1e-9 {
                let dt = frames[i % 4].min(2.5 - a.time());
                a.advance(dt, &mut ());
                i += 1;
            }
            let mut b = sim(&SIDE_BY_SIDE);
            b.set_drive(Drive::Script(choice));
            // Put b somewhere else first: seeking must not depend on the past.
            b.paused = false;
            b.advance(0.2, &mut ());
            b.reclutch();
            b.advance(0.1, &mut ());
            let mut rec = Recording::new(3, 3000);
            b.seek(a.time(), &mut rec);
            assert_eq!(a.steps(), b.steps());
            assert_eq!(rec.lane(0).len() as u64, b.steps());
            for lane in 0..3 {
                let (la, lb) = (&a.session().lanes()[lane], &b.session().lanes()[lane]);
                assert_eq!(la.joints(), lb.joints(), "{choice:?} lane {lane}");
                assert_eq!(la.last(), lb.last());
                assert_eq!(rec.lane(lane).last(), lb.last());
            }
            assert_eq!(a.summaries(), b.summaries());
            // Seeking back to 0 is the state right after choosing the script.
            b.seek(0.0, &mut ());
            assert_eq!(b.steps(), 0);
            assert!(b.last().is_none());
            assert_eq!(
                b.session().lanes()[0].joints(),
                choice.script().q0,
                "slaves back at q0"
            );
        }
    }

    #[test]
    fn a_script_stops_at_its_end() {
        let mut s = sim(&[Method::Iom]);
        s.set_drive(Drive::Script(ScriptChoice::FreeMotion));
        assert!(s.paused, "a new script waits for play");
        let d = ScriptChoice::FreeMotion.script().duration();
        s.seek(d - 0.01, &mut ());
        s.paused = false;
        let n = s.advance(0.2, &mut ());
        assert_eq!(n, 10);
        assert!(s.finished() && s.paused);
        assert!(!s.single_step(&mut ()));
        s.seek(f64::NAN, &mut ());
        assert_eq!(s.steps(), 0);
    }

    #[test]
    fn side_by_side_lanes_get_the_same_master_input() {
        let mut s = sim(&SIDE_BY_SIDE);
        s.set_drive(Drive::Script(ScriptChoice::Rotations(Configuration::Two)));
        s.paused = false;
        let mut raw: Vec<Vec<(f64, Vector3<f64>, Rot)>> = vec![Vec::new(); 3];
        let mut biases = Vec::new();
        for _ in 0..30 {
            s.advance(0.05, &mut |lane: usize, r: &StepRecord| {
                raw[lane].push((r.t, r.p_m, r.r_m))
            });
        }
        for l in s.session().lanes() {
            biases.push(*l.bias());
        }
        assert_eq!(raw[0].len(), 1500);
        // Undo each lane's eq 30 offsets: every lane saw the script's raw master at
        // each t.
        let script = ScriptChoice::Rotations(Configuration::Two).script();
        for (lane, recs) in raw.iter().enumerate() {
            for (k, (t, p, r)) in recs.iter().enumerate() {
                assert_eq!(*t, k as f64 * 1e-3);
                let m = script.sample(*t);
                let (pr, rr) = raw_from_compensated(&biases[lane], p, r);
                assert!((pr - m.p).norm() < 1e-12, "k {k} lane {lane}");
                assert!(so3::distance(&rr, &m.r) < 1e-12, "k {k} lane {lane}");
            }
        }
        // ... and the slaves differ (each its own).
        let q = |i: usize| s.session().lanes()[i].joints();
        assert!((q(0) - q(1)).norm() > 1e-4);
        assert_eq!(s.summaries().len(), 3);
        assert!(s.summaries().iter().all(|x| x.steps == 1500));
    }

    #[test]
    fn manual_master_moves_the_slave_and_iom_stays_on_gamma() {
        let mut s = sim(&SIDE_BY_SIDE);
        s.advance(0.01, &mut ());
        let (p0, r0) = s.master_world();
        let pose0 = s.session().slave_pose(0).unwrap();
        // After the first clutch the compensated master is the slave's pose.
        assert!((p0 - pose0.p).norm() < 1e-12);
        assert!(so3::distance(&r0, &pose0.r) < 1e-12);
        let target_p = p0 + Vector3::new(0.05, -0.03, 0.04);
        let target_r = so3::exp(&Vector3::new(0.3, -0.2, 0.4)) * r0;
        s.set_master_world(target_p, target_r);
        let (p1, r1) = s.master_world();
        assert!((p1 - target_p).norm() < 1e-12);
        assert!(so3::distance(&r1, &target_r) < 1e-12);
        let mut worst: f64 = 0.0;
        for _ in 0..60 {
            s.advance(1.0 / 30.0, &mut |lane: usize, r: &StepRecord| {
                if lane == 0 {
                    worst = worst.max(kappa_alignment(&r.r_m, &r.r_sd, &r.kappa));
                }
            });
        }
        assert!(worst <= 1e-9, "IOM κ misalignment {worst}");
        assert!(s.summaries()[0].kappa_max <= 1e-9);
        let last = s.last().unwrap();
        assert!(
            (last.p_s - target_p).norm() < 1e-3,
            "{}",
            (last.p_s - target_p).norm()
        );
        assert!(last.tracking_error() < 1e-3, "{}", last.tracking_error());
        assert!(so3::distance(&last.r_s, &pose0.r) > 0.1, "R_s followed");
        // DMM asks for R_m itself, which needs the missing rotation about κ = x: the
        // 5-DoF wrist cannot follow.
        assert!(
            s.summaries()[1].tracking_now > 0.05,
            "{:?}",
            s.summaries()[1]
        );
        assert_eq!(s.summaries()[1].kappa_steps, 0, "DMM discards nothing");
        assert!(s.summaries()[0].kappa_steps > 0);
    }

    #[test]
    fn reclutch_maps_the_current_master_to_the_current_slave() {
        let mut s = sim(&[Method::Iom]);
        s.advance(0.01, &mut ());
        let (p0, r0) = s.master_world();
        s.set_master_world(p0 + Vector3::new(0.0, 0.0, 0.05), r0);
        s.advance(0.5, &mut ());
        let slave = s.session().slave_pose(0).unwrap();
        let raw = s.master_raw();
        s.reclutch();
        s.single_step(&mut ());
        let b = s.session().lanes()[0].bias();
        assert!((b.p_m0 - raw.0).norm() < 1e-15);
        assert!((b.p_s0 - slave.p).norm() < 1e-15);
        // The master now maps onto where the slave was: the slave stays put.
        let (pm, _) = s.master_world();
        assert!((pm - slave.p).norm() < 1e-12);
        let before = s.session().slave_pose(0).unwrap();
        s.advance(0.2, &mut ());
        assert!((s.session().slave_pose(0).unwrap().p - before.p).norm() < 1e-6);
    }

    #[test]
    fn joints_placement_reset_and_reconfiguration() {
        let mut s = sim(&[Method::Iom, Method::Dmm]);
        let mut q = TeleopMan::HOME;
        q[4] = 9.0; // beyond the limit: clamped
        q[0] = 0.4;
        s.set_joints(q).unwrap();
        let got = s.session().lanes()[1].joints();
        assert_eq!(got[4], s.config().model.q_max[4]);
        assert_eq!(got[0], 0.4);
        assert!(s.limit_margins(1).unwrap()[4].abs() < 1e-15);
        assert!(s.set_joints(Joints::from([f64::NAN; 5])).is_err());
        s.advance(0.1, &mut ());
        // A new lane set keeps the joints of the methods that stay.
        s.select(1);
        let q_dmm = s.session().lanes()[1].joints();
        s.set_config(SessionConfig::default(), &[Method::Dmm, Method::Iom])
            .unwrap();
        assert_eq!(s.session().lanes()[0].joints(), q_dmm);
        assert_eq!(s.methods()[s.selected()], Method::Dmm);
        assert!(s.set_config(SessionConfig::default(), &[]).is_err());
        s.reset();
        assert_eq!(s.steps(), 0);
        assert_eq!(s.session().lanes()[0].joints(), TeleopMan::HOME);
    }
}
