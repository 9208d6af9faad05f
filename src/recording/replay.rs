//! Replaying a recording through one or more mapping methods (lanes), one item at a time,
//! in constant memory.
//!
//! Each lane is the node's own engine ([`SessionEngine`] or the ideal [`SimEngine`]) fed
//! exactly as the live node feeds it: master samples with their header stamps (the
//! session integrates the real Δt between them, capped: [`crate::session::clock`]), joint
//! states, clutch requests. So a replay of the node's recording with the node's settings
//! reproduces its outputs bit for bit, and the same items give the same steps on every
//! platform.
//!
//! Besides the steps, the replay reports [`Marker`]s: clutch events, stale gaps, samples
//! refused (non-finite, zero quaternion), degenerate and near-degenerate mappings (entering
//! the band only, not every sample in it), and in [`ReplaySummary`] the worst tracking
//! error per lane.

use nalgebra::Vector3;

use super::{Event, Item, JointSample, MasterPose};
use crate::geometry::{Degeneracy, Method, Rot, so3};
use crate::net::engine::{
    EngineOutput, NodeEngine, SessionEngine, SimEngine, SimEngineConfig, StampedMasterSample,
};
use crate::net::protocol::{Header, JointState, Stamp};
use crate::robot::Joints;
use crate::session::clock::{StampClock, StepTiming};
use crate::session::{SessionConfig, SessionError, StepRecord};

/// Which engine each lane runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EngineKind {
    /// The Teleop-Man session: eq 30, the mapping, the two-layer controller, FK.
    #[default]
    Session,
    /// The ideal slave of [`SimEngine`]: R_s = R_sd after every step.
    Ideal,
}

/// Everything a replay needs besides the items.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySettings {
    /// The engine of every lane.
    pub engine: EngineKind,
    /// One lane per method, in this order.
    pub methods: Vec<Method>,
    /// The session engine's configuration (model, controller, FOP, κ, ᵒR_m).
    pub session: SessionConfig,
    /// The session engine's initial joints.
    pub q0: Joints,
    /// The joint names the session engine reads from joint states.
    pub joint_names: [String; 5],
    /// The ideal engine's configuration (its `method` is replaced per lane).
    pub ideal: SimEngineConfig,
    /// Stamp → Δt (the session engine), and the stale timeout of the markers.
    pub timing: StepTiming,
    /// A margin (rad) below which an IOM step counts as near-degenerate.
    pub near_degenerate_rad: f64,
}

impl Default for ReplaySettings {
    fn default() -> Self {
        Self {
            engine: EngineKind::Session,
            methods: vec![Method::Iom],
            session: SessionConfig::default(),
            q0: crate::robot::TeleopMan::HOME,
            joint_names: SessionEngine::default_joint_names(),
            ideal: SimEngineConfig::default(),
            timing: StepTiming::default(),
            near_degenerate_rad: 0.1,
        }
    }
}

/// What a [`Marker`] marks.
#[derive(Debug, Clone, PartialEq)]
pub enum MarkerKind {
    /// A clutch / re-clutch event.
    Clutch,
    /// No master sample for longer than the stale timeout.
    StaleGap {
        /// The gap, s.
        gap_s: f64,
    },
    /// A master sample's stamp did not advance (duplicate or out of order).
    NonIncreasingStamp,
    /// A master sample was refused (and skipped).
    Refused {
        /// Why.
        reason: String,
    },
    /// A joint state was refused by a lane's engine.
    JointsRefused {
        /// The lane.
        lane: usize,
        /// Why.
        reason: String,
    },
    /// An IOM step entered the degenerate set ([`Degeneracy::Degenerate`]).
    Degenerate {
        /// The lane.
        lane: usize,
        /// The status.
        status: Degeneracy,
    },
    /// An IOM step entered the band near the degenerate set (status near-degenerate, or a
    /// margin below [`ReplaySettings::near_degenerate_rad`]).
    NearDegenerate {
        /// The lane.
        lane: usize,
        /// π − d∠(R_s, R⊥), rad.
        margin_rad: f64,
    },
}

/// A point of interest in the replay, to jump to.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Index of the master sample it belongs to (the next one for events between samples).
    pub sample: u64,
    /// The item's log time, ns.
    pub log_time_ns: u64,
    /// What happened.
    pub kind: MarkerKind,
}

/// One lane's step, as a sink sees it.
#[derive(Debug, Clone, Copy)]
pub struct ReplayStep<'a> {
    /// The lane.
    pub lane: usize,
    /// Its method.
    pub method: Method,
    /// The master sample's index in the replay (0-based, refused samples not counted).
    pub sample: u64,
    /// The item's log time, ns.
    pub log_time_ns: u64,
    /// The raw master sample as recorded.
    pub master: &'a MasterPose,
    /// The slave's position before this step (what the mapping saw).
    pub p_s_before: Vector3<f64>,
    /// The slave's orientation before this step.
    pub r_s_before: Rot,
    /// The engine's output.
    pub out: &'a EngineOutput,
    /// The session record (session engine only).
    pub record: Option<&'a StepRecord>,
}

/// Where replayed steps and markers go.
pub trait ReplaySink {
    /// Every item fed, before the steps it causes (default: ignored).
    fn input(&mut self, _item: &Item) {}
    /// One lane's step.
    fn step(&mut self, step: &ReplayStep<'_>);
    /// A marker (default: ignored).
    fn marker(&mut self, _marker: &Marker) {}
}

impl<F: FnMut(&ReplayStep<'_>)> ReplaySink for F {
    fn step(&mut self, step: &ReplayStep<'_>) {
        self(step)
    }
}

/// Counts and extremes over a whole replay.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplaySummary {
    /// Master samples stepped.
    pub samples: u64,
    /// Master samples refused.
    pub refused: u64,
    /// Joint states applied (to every lane).
    pub joint_states: u64,
    /// Clutch events.
    pub clutches: u64,
    /// Stale gaps.
    pub stale_gaps: u64,
    /// Stamps that did not advance.
    pub non_increasing: u64,
    /// First and last master stamp, ns.
    pub stamp_range_ns: Option<(i64, i64)>,
    /// Per lane: the worst tracking error ‖log(R_sᵀR_sd)‖ (rad) and the sample index.
    pub worst_tracking: Vec<Option<(f64, u64)>>,
    /// Per lane: degenerate steps.
    pub degenerate: Vec<u64>,
}

struct LaneState {
    method: Method,
    engine: Box<dyn NodeEngine>,
    p_s: Vector3<f64>,
    r_s: Rot,
    in_band: bool,
    degenerate: bool,
}

/// A replay in progress.
pub struct Replay {
    settings: ReplaySettings,
    lanes: Vec<LaneState>,
    clock: StampClock,
    summary: ReplaySummary,
}

impl Replay {
    /// A replay with fresh engines.
    pub fn new(settings: ReplaySettings) -> Result<Self, SessionError> {
        if settings.methods.is_empty() {
            return Err(SessionError::NoLanes);
        }
        let mut lanes = Vec::with_capacity(settings.methods.len());
        for &m in &settings.methods {
            let (engine, p_s, r_s): (Box<dyn NodeEngine>, _, _) = match settings.engine {
                EngineKind::Session => {
                    let e = SessionEngine::new(
                        settings.session.clone(),
                        m,
                        settings.q0,
                        settings.joint_names.clone(),
                    )?
                    .with_timing(settings.timing);
                    let pose = e.session().slave_pose(0)?;
                    (Box::new(e), pose.p, pose.r)
                }
                EngineKind::Ideal => {
                    let cfg = SimEngineConfig {
                        method: m,
                        ..settings.ideal.clone()
                    };
                    let (p, r) = (cfg.p_s0, cfg.r_s0);
                    (Box::new(SimEngine::new(cfg)), p, r)
                }
            };
            lanes.push(LaneState {
                method: m,
                engine,
                p_s,
                r_s,
                in_band: false,
                degenerate: false,
            });
        }
        let n = lanes.len();
        Ok(Self {
            clock: StampClock::new(settings.timing),
            settings,
            lanes,
            summary: ReplaySummary {
                worst_tracking: vec![None; n],
                degenerate: vec![0; n],
                ..ReplaySummary::default()
            },
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ReplaySettings {
        &self.settings
    }

    /// The counts so far.
    pub fn summary(&self) -> &ReplaySummary {
        &self.summary
    }

    /// The lanes' methods.
    pub fn methods(&self) -> &[Method] {
        &self.settings.methods
    }

    /// Feed one item; steps and markers go to `sink`. Bad samples are refused with a
    /// marker, never an error: a replay always runs to the end of its input.
    pub fn feed<S: ReplaySink>(&mut self, item: &Item, sink: &mut S) {
        sink.input(item);
        match &item.event {
            Event::Master(m) => self.master(item.log_time_ns, m, sink),
            Event::Joints(js) => self.joints(item.log_time_ns, js, sink),
            Event::Clutch { .. } => {
                for l in &mut self.lanes {
                    l.engine.reclutch();
                }
                self.summary.clutches += 1;
                sink.marker(&Marker {
                    sample: self.summary.samples,
                    log_time_ns: item.log_time_ns,
                    kind: MarkerKind::Clutch,
                });
            }
        }
    }

    fn joints<S: ReplaySink>(&mut self, log_time_ns: u64, js: &JointSample, sink: &mut S) {
        let msg = JointState {
            header: Header {
                seq: None,
                stamp: Stamp::from_signed_nanos(js.stamp_ns),
                frame_id: String::new(),
            },
            name: js.name.clone(),
            position: js.position.clone(),
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        let mut applied = false;
        for (i, l) in self.lanes.iter_mut().enumerate() {
            match l.engine.joint_states(&msg) {
                Ok(_) => applied = true,
                Err(e) => sink.marker(&Marker {
                    sample: self.summary.samples,
                    log_time_ns,
                    kind: MarkerKind::JointsRefused {
                        lane: i,
                        reason: e.to_string(),
                    },
                }),
            }
        }
        if applied {
            self.summary.joint_states += 1;
        }
    }

    fn master<S: ReplaySink>(&mut self, log_time_ns: u64, m: &MasterPose, sink: &mut S) {
        let sample_index = self.summary.samples;
        let refuse = |sink: &mut S, summary: &mut ReplaySummary, reason: String| {
            summary.refused += 1;
            sink.marker(&Marker {
                sample: sample_index,
                log_time_ns,
                kind: MarkerKind::Refused { reason },
            });
        };
        if !m.p.iter().all(|x| x.is_finite()) {
            return refuse(sink, &mut self.summary, "non-finite position".into());
        }
        let r_m = match so3::rot_from_wxyz("master orientation", m.r_wxyz) {
            Ok(r) => r,
            Err(e) => return refuse(sink, &mut self.summary, e.to_string()),
        };
        let tick = self.clock.tick(m.stamp_ns);
        let mark = |sink: &mut S, kind| {
            sink.marker(&Marker {
                sample: sample_index,
                log_time_ns,
                kind,
            })
        };
        if let Some(gap_s) = tick.stale_gap_s {
            self.summary.stale_gaps += 1;
            mark(sink, MarkerKind::StaleGap { gap_s });
        }
        if tick.non_increasing {
            self.summary.non_increasing += 1;
            mark(sink, MarkerKind::NonIncreasingStamp);
        }
        let sample = StampedMasterSample {
            header: Header {
                seq: None,
                stamp: Stamp::from_signed_nanos(m.stamp_ns),
                frame_id: String::new(),
            },
            p_m: Vector3::from(m.p),
            r_m,
        };
        let near = self.settings.near_degenerate_rad;
        let mut stepped = false;
        for (i, l) in self.lanes.iter_mut().enumerate() {
            let out = match l.engine.step(&sample) {
                Ok(o) => o,
                Err(e) => {
                    mark(
                        sink,
                        MarkerKind::Refused {
                            reason: format!("lane {i}: {e}"),
                        },
                    );
                    continue;
                }
            };
            stepped = true;
            let record = l.engine.last_record();
            sink.step(&ReplayStep {
                lane: i,
                method: l.method,
                sample: sample_index,
                log_time_ns,
                master: m,
                p_s_before: l.p_s,
                r_s_before: l.r_s,
                out: &out,
                record,
            });
            let err = match record {
                Some(r) => r.tracking_error(),
                None => so3::distance(&out.r_s, &out.map.r_sd),
            };
            let worst = &mut self.summary.worst_tracking[i];
            if worst.is_none_or(|(w, _)| err > w) {
                *worst = Some((err, sample_index));
            }
            let degenerate = out.map.status == Degeneracy::Degenerate;
            if degenerate {
                self.summary.degenerate[i] += 1;
                if !l.degenerate {
                    mark(
                        sink,
                        MarkerKind::Degenerate {
                            lane: i,
                            status: out.map.status,
                        },
                    );
                }
            }
            l.degenerate = degenerate;
            let in_band = out.map.status == Degeneracy::NearDegenerate
                || out.map.degenerate_margin.is_some_and(|g| g < near);
            if in_band && !l.in_band && !degenerate {
                mark(
                    sink,
                    MarkerKind::NearDegenerate {
                        lane: i,
                        margin_rad: out.map.degenerate_margin.unwrap_or(0.0),
                    },
                );
            }
            l.in_band = in_band;
            l.p_s = out.p_s;
            l.r_s = out.r_s;
        }
        if stepped {
            self.summary.samples += 1;
            let r = self
                .summary
                .stamp_range_ns
                .get_or_insert((m.stamp_ns, m.stamp_ns));
            r.0 = r.0.min(m.stamp_ns);
            r.1 = r.1.max(m.stamp_ns);
        }
    }
}
