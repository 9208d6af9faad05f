//! Logging sessions to Rerun: [`RerunSink`] turns each lane's [`StepRecord`]s into Rerun
//! entities on two timelines, with a blueprint of the robot view, the angle-axis ball
//! and the plot rows of Figs. 6, 7 and 9. The entity paths and timelines are the
//! interface (docs/rerun.md lists them):
//!
//! - timelines `stamp` (the master sample's time: a timestamp for live input, a duration
//!   for scripted runs, see [`StampKind`]) and `sim_time` (the duration since the first
//!   stamp the sink saw);
//! - `world/<lane>/robot/link<j>`: the Teleop-Man's links (static geometry in each link's
//!   frame, [`shapes::link_shapes`]) moved by a `Transform3D` per link when q changes;
//!   `world/<lane>/robot/base`: the gantry's floor rails (static, [`shapes::base_strips`]);
//!   `world/<lane>/master`, `slave`, `slave_desired`: `Transform3D` with axes (R_m after
//!   eq 30, R_s, R_sd); `world/<lane>/kappa`: κ at the wrist (R_s κ, eq 27) as `Arrows3D`;
//! - `ball/boundary`: the sphere ‖ω‖ = π (static); `ball/<lane>/log_m`, `log_s`,
//!   `log_sd`: `Points3D`; `ball/<lane>/gamma` (γ(θ), eq 8) and `gamma_perp` (γ⊥, eq 12):
//!   `LineStrips3D`, split at the boundary;
//! - `plots/<lane>/<name>` for every [`Plot`]: `Scalars` with static `SeriesLines`;
//! - `events` and `events/<lane>`: `TextLog` (clutch, errors; degenerate episodes).
//!
//! Two modes ([`LogMode`]): `Buffered` collects columns and writes them with
//! `send_columns` in chunks (experiments, replays: the whole run at once); `PerStep` logs
//! every step as it comes (live streaming). In both, the scalars are logged every step and
//! the 3D entities at [`SinkOptions::spatial_hz`] on the `sim_time` grid.

pub mod blueprint;
pub mod experiment;
pub mod live;
pub mod shapes;
pub mod style;

use std::path::Path;
use std::time::Duration;

use rerun::external::re_log_types::{EntityPath, EntityPathPart};
use rerun::log::TimeColumn;
use rerun::{RecordingStream, RecordingStreamBuilder, TimeCell};

use crate::geometry::{Degeneracy, FopOptions, Method, so3};
use crate::robot::{Joints, N_JOINTS, RobotModel};
use crate::session::StepRecord;
use shapes::{f32x3, f32xyzw};

/// The application id of every recording (the viewer groups recordings and blueprints
/// by it).
pub const APP_ID: &str = "iom-viz";

/// Length of the axes drawn on the master, slave and desired frames, m (the app's
/// `TRIAD_LEN`).
pub const TRIAD_LEN: f32 = 0.16;

/// Errors of the Rerun sink.
#[derive(Debug, thiserror::Error)]
pub enum RerunLogError {
    /// The recording stream refused the data or could not be created (file, connection,
    /// viewer process).
    #[error("rerun: {0}")]
    Stream(#[from] rerun::RecordingStreamError),
    /// A batch could not be serialised into Arrow.
    #[error("rerun: {0}")]
    Serialization(#[from] rerun::SerializationError),
    /// Flushing did not complete (timeout or a failed sink).
    #[error("rerun: flushing the recording failed: {0}")]
    Flush(#[from] rerun::sink::SinkFlushError),
    /// A sink needs at least one lane.
    #[error("a Rerun sink needs at least one lane")]
    NoLanes,
    /// No lane with this index.
    #[error("no lane {index} (the sink has {lanes})")]
    NoSuchLane {
        /// Requested index.
        index: usize,
        /// Number of lanes.
        lanes: usize,
    },
    /// A lane name that cannot be one entity path part (empty, or with a `/`).
    #[error("bad lane name {0:?}: a lane name must be non-empty and contain no '/'")]
    BadLaneName(String),
    /// Two lanes with one name would log onto the same entities.
    #[error("two lanes are named {0:?}")]
    DuplicateLane(String),
    /// An option out of range.
    #[error("invalid Rerun sink option: {0}")]
    InvalidOption(&'static str),
}

/// One lane of the sink: its entity-path name, its method (colours) and the session it
/// belongs to (lanes of one group share a robot view in the blueprint).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LaneSpec {
    /// The `<lane>` of the entity paths.
    pub name: String,
    /// The lane's mapping method.
    pub method: Method,
    /// The session the lane belongs to; `None` puts it in one shared group.
    pub group: Option<String>,
}

impl LaneSpec {
    /// A lane named after its method, in the shared group.
    pub fn of_method(method: Method) -> Self {
        Self {
            name: method.name().to_string(),
            method,
            group: None,
        }
    }

    /// One lane per method, named after the methods: the lanes of one [`crate::session::Session`].
    pub fn of_methods(methods: &[Method]) -> Vec<Self> {
        methods.iter().copied().map(Self::of_method).collect()
    }
}

/// How the stamps passed to the sink are shown on the `stamp` timeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StampKind {
    /// Nanoseconds since the Unix epoch (live input, recordings of it).
    Timestamp,
    /// Nanoseconds since the script's start (scripted runs, whose t starts at 0).
    Duration,
}

/// Buffered columns or one log call per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogMode {
    /// Collect columns and write them with `send_columns` whenever a lane has
    /// `chunk_rows` steps (and on [`RerunSink::flush`]): for experiments and replays.
    Buffered {
        /// Steps per written chunk.
        chunk_rows: usize,
    },
    /// Log each step when it comes: for live streaming.
    PerStep,
}

/// Options of a [`RerunSink`].
#[derive(Debug, Clone, PartialEq)]
pub struct SinkOptions {
    /// Buffered or per step.
    pub mode: LogMode,
    /// What the stamps are.
    pub stamp: StampKind,
    /// Rate of the 3D entities (robot, frames, κ, ball) on the `sim_time` grid: a step
    /// is drawn when it is the first in its 1/rate slot. `None` draws every step.
    pub spatial_hz: Option<f64>,
    /// The robot model the links are drawn from.
    pub model: RobotModel,
    /// Thresholds of the degenerate set, for the FOP of γ⊥.
    pub fop: FopOptions,
    /// Send the layout ([`blueprint::blueprint`]) with the recording.
    pub blueprint: bool,
    /// The longest [`RerunSink::finish`] waits for the data to reach its destination.
    pub flush_timeout: Duration,
}

/// Steps per chunk of [`SinkOptions::buffered`]: 16 Ki rows of three f64 are 384 KiB per
/// series, large enough that a chunk's overhead is negligible.
pub const DEFAULT_CHUNK_ROWS: usize = 16_384;

/// The 3D rate of both presets: a display's frame rate.
pub const DEFAULT_SPATIAL_HZ: f64 = 60.0;

impl SinkOptions {
    /// Experiments and replays: buffered columns, stamps as durations, 3D at 60 Hz.
    pub fn buffered() -> Self {
        Self {
            mode: LogMode::Buffered {
                chunk_rows: DEFAULT_CHUNK_ROWS,
            },
            stamp: StampKind::Duration,
            spatial_hz: Some(DEFAULT_SPATIAL_HZ),
            model: RobotModel::default(),
            fop: FopOptions::default(),
            blueprint: true,
            flush_timeout: Duration::from_secs(30),
        }
    }

    /// Live streaming: a log call per step, stamps as timestamps, 3D at 60 Hz.
    pub fn live() -> Self {
        Self {
            mode: LogMode::PerStep,
            stamp: StampKind::Timestamp,
            ..Self::buffered()
        }
    }

    fn validate(&self) -> Result<(), RerunLogError> {
        if let LogMode::Buffered { chunk_rows: 0 } = self.mode {
            return Err(RerunLogError::InvalidOption(
                "chunk_rows must be at least 1",
            ));
        }
        if let Some(hz) = self.spatial_hz
            && !(hz.is_finite() && hz > 0.0)
        {
            return Err(RerunLogError::InvalidOption(
                "spatial_hz must be finite and > 0 (None draws every step)",
            ));
        }
        Ok(())
    }
}

/// One plotted quantity of a lane: `plots/<lane>/<name>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Plot {
    /// ‖log(R_sᵀR_sd)‖, rad.
    TrackingError,
    /// The angle between log(R_mᵀR_sd) and ±κ, rad; not logged while nothing is discarded.
    KappaMisalignment,
    /// θ_min (eq 11), rad; IOM and DMM only.
    ThetaMin,
    /// π − d∠(R_s, R⊥), the margin from the degenerate set, rad; IOM only.
    DegenerateMargin,
    /// log(R_sᵀR_sd), wrist frame (x, y, z).
    ETrack,
    /// log(R_mᵀR_sd), what the mapping discarded, wrist frame (x, y, z).
    EBias,
    /// κ̄ of eq 31 (x, y, z).
    KappaBar,
    /// log(R_mᵀR_s), the master–slave error of Fig. 6 (x, y, z).
    EMasterSlave,
}

/// Number of [`Plot`]s.
pub const N_PLOTS: usize = 8;

impl Plot {
    /// Every plot, in entity order.
    pub const ALL: [Plot; N_PLOTS] = [
        Plot::TrackingError,
        Plot::KappaMisalignment,
        Plot::ThetaMin,
        Plot::DegenerateMargin,
        Plot::ETrack,
        Plot::EBias,
        Plot::KappaBar,
        Plot::EMasterSlave,
    ];

    /// The entity name under `plots/<lane>/`.
    pub fn name(self) -> &'static str {
        match self {
            Plot::TrackingError => "tracking_error",
            Plot::KappaMisalignment => "kappa_misalignment",
            Plot::ThetaMin => "theta_min",
            Plot::DegenerateMargin => "degenerate_margin",
            Plot::ETrack => "e_track",
            Plot::EBias => "e_bias",
            Plot::KappaBar => "kappa_bar",
            Plot::EMasterSlave => "e_master_slave",
        }
    }

    /// Scalars per row: 1 or 3.
    pub fn width(self) -> usize {
        match self {
            Plot::TrackingError
            | Plot::KappaMisalignment
            | Plot::ThetaMin
            | Plot::DegenerateMargin => 1,
            Plot::ETrack | Plot::EBias | Plot::KappaBar | Plot::EMasterSlave => 3,
        }
    }

    /// The plot's value in a record (`None`: no row this step).
    pub fn value(self, r: &StepRecord) -> Option<[f64; 3]> {
        let v3 = |v: &nalgebra::Vector3<f64>| [v.x, v.y, v.z];
        match self {
            Plot::TrackingError => Some([r.tracking_error(), 0.0, 0.0]),
            Plot::KappaMisalignment => r.kappa_misalignment().map(|a| [a, 0.0, 0.0]),
            Plot::ThetaMin => r.theta_min.map(|t| [t, 0.0, 0.0]),
            Plot::DegenerateMargin => r.degenerate_margin.map(|m| [m, 0.0, 0.0]),
            Plot::ETrack => Some(v3(&r.e_track)),
            Plot::EBias => Some(v3(&r.e_bias)),
            Plot::KappaBar => Some(v3(&r.kappa_bar)),
            Plot::EMasterSlave => Some(v3(&r.e_master_slave())),
        }
    }

    /// Series names and colours, as the app's plots draw them.
    fn series(self, method: Method) -> (Vec<&'static str>, Vec<style::Rgba>, f32) {
        match self {
            Plot::TrackingError => (vec!["‖e_track‖"], vec![style::method_color(method)], 1.5),
            Plot::KappaMisalignment => (
                vec!["∠(e_bias, ±κ)"],
                vec![style::method_color(method)],
                1.5,
            ),
            Plot::ThetaMin => (vec!["θ_min"], vec![style::PLOT_THETA], 1.5),
            Plot::DegenerateMargin => (vec!["margin"], vec![style::PLOT_MARGIN], 1.5),
            Plot::ETrack | Plot::EBias | Plot::EMasterSlave => {
                (vec!["e_x", "e_y", "e_z"], style::PLOT_AXIS.to_vec(), 1.5)
            }
            Plot::KappaBar => (vec!["κ_x", "κ_y", "κ_z"], style::PLOT_KAPPA.to_vec(), 5.0),
        }
    }
}

/// Severity of a [`RerunSink::log_event`] entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventLevel {
    /// Clutch, mode changes.
    Info,
    /// Degenerate samples, dropped input.
    Warn,
    /// Errors.
    Error,
}

impl EventLevel {
    fn rerun(self) -> &'static str {
        match self {
            EventLevel::Info => rerun::TextLogLevel::INFO,
            EventLevel::Warn => rerun::TextLogLevel::WARN,
            EventLevel::Error => rerun::TextLogLevel::ERROR,
        }
    }
}

/// The entity paths of one lane.
#[derive(Debug, Clone)]
struct Paths {
    master: EntityPath,
    slave: EntityPath,
    slave_desired: EntityPath,
    kappa: EntityPath,
    links: [EntityPath; N_JOINTS],
    base: EntityPath,
    log_m: EntityPath,
    log_s: EntityPath,
    log_sd: EntityPath,
    gamma: EntityPath,
    gamma_perp: EntityPath,
    plots: [EntityPath; N_PLOTS],
    events: EntityPath,
}

fn path(parts: &[&str]) -> EntityPath {
    EntityPath::new(parts.iter().map(|p| EntityPathPart::new(*p)).collect())
}

impl Paths {
    fn new(lane: &str) -> Self {
        let w = |leaf: &str| path(&["world", lane, leaf]);
        let b = |leaf: &str| path(&["ball", lane, leaf]);
        Self {
            master: w("master"),
            slave: w("slave"),
            slave_desired: w("slave_desired"),
            kappa: w("kappa"),
            links: std::array::from_fn(|j| {
                path(&["world", lane, "robot", &format!("link{}", j + 1)])
            }),
            base: path(&["world", lane, "robot", "base"]),
            log_m: b("log_m"),
            log_s: b("log_s"),
            log_sd: b("log_sd"),
            gamma: b("gamma"),
            gamma_perp: b("gamma_perp"),
            plots: Plot::ALL.map(|p| path(&["plots", lane, p.name()])),
            events: path(&["events", lane]),
        }
    }
}

/// The entity path of a lane's entity, e.g. `lane_path("world", "iom", "slave")`: the
/// same escaping as the sink's (for blueprints and readers).
pub fn lane_path(root: &str, lane: &str, leaf: &str) -> EntityPath {
    let mut parts = vec![root, lane];
    parts.extend(leaf.split('/'));
    path(&parts)
}

/// `<root>/<lane>`, escaped as the sink escapes it.
pub fn lane_root(root: &str, lane: &str) -> EntityPath {
    path(&[root, lane])
}

/// One time series being collected.
#[derive(Debug, Clone, Default)]
struct Series {
    stamp: Vec<i64>,
    sim: Vec<i64>,
    values: Vec<f64>,
}

impl Series {
    fn clear(&mut self) {
        self.stamp.clear();
        self.sim.clear();
        self.values.clear();
    }
}

/// Translations and quaternions of one `Transform3D` entity being collected.
#[derive(Debug, Clone, Default)]
struct PoseColumns {
    t: Vec<[f32; 3]>,
    q: Vec<[f32; 4]>,
}

impl PoseColumns {
    fn push(&mut self, (t, q): ([f32; 3], [f32; 4])) {
        self.t.push(t);
        self.q.push(q);
    }

    fn columns(
        &self,
    ) -> rerun::SerializationResult<impl Iterator<Item = rerun::SerializedComponentColumn>> {
        rerun::Transform3D::update_fields()
            .with_many_translation(self.t.iter().copied())
            .with_many_quaternion(self.q.iter().map(|q| rerun::Quaternion::from_xyzw(*q)))
            .columns_of_unit_batches()
    }
}

/// The 3D rows being collected.
#[derive(Debug, Clone, Default)]
struct SpatialColumns {
    stamp: Vec<i64>,
    sim: Vec<i64>,
    /// master, slave, slave_desired: translation and quaternion.
    frames: [PoseColumns; 3],
    kappa_origin: Vec<[f32; 3]>,
    kappa_vector: Vec<[f32; 3]>,
    /// log R_m, log R_s, log R_sd.
    points: [Vec<[f32; 3]>; 3],
    gamma: Vec<Vec<[f32; 3]>>,
    gamma_rows: Vec<usize>,
    perp: Vec<Vec<[f32; 3]>>,
    perp_rows: Vec<usize>,
}

/// The link poses being collected (rows only where q changed).
#[derive(Debug, Clone, Default)]
struct RobotColumns {
    stamp: Vec<i64>,
    sim: Vec<i64>,
    links: [PoseColumns; N_JOINTS],
}

#[derive(Debug, Clone)]
struct Lane {
    spec: LaneSpec,
    paths: Paths,
    /// The `sim_time` slot of the last 3D row.
    last_slot: Option<i64>,
    last_q: Option<Joints>,
    status: Degeneracy,
    /// Samples in the current non-regular episode.
    episode: u64,
    series: [Series; N_PLOTS],
    spatial: SpatialColumns,
    robot: RobotColumns,
}

/// One lane's 3D data at one step.
struct SpatialRow {
    frames: [([f32; 3], [f32; 4]); 3],
    kappa_origin: [f32; 3],
    kappa_vector: [f32; 3],
    points: [[f32; 3]; 3],
    gamma: Vec<Vec<[f32; 3]>>,
    perp: Vec<Vec<[f32; 3]>>,
}

fn strips(c: &crate::geometry::curve::BallCurve) -> Vec<Vec<[f32; 3]>> {
    c.pieces
        .iter()
        .map(|p| p.iter().map(f32x3).collect())
        .collect()
}

fn rgba(c: style::Rgba) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

/// Logs the steps of N lanes to a [`RecordingStream`]; see the module docs for what goes
/// where.
pub struct RerunSink {
    rec: RecordingStream,
    opts: SinkOptions,
    lanes: Vec<Lane>,
    start_ns: Option<i64>,
    period_ns: Option<i64>,
    events: EntityPath,
}

impl std::fmt::Debug for RerunSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RerunSink")
            .field("lanes", &self.lanes.len())
            .field("opts", &self.opts)
            .finish_non_exhaustive()
    }
}

fn validate_lanes(lanes: &[LaneSpec]) -> Result<(), RerunLogError> {
    if lanes.is_empty() {
        return Err(RerunLogError::NoLanes);
    }
    for (i, l) in lanes.iter().enumerate() {
        if l.name.is_empty() || l.name.contains('/') {
            return Err(RerunLogError::BadLaneName(l.name.clone()));
        }
        if lanes[..i].iter().any(|o| o.name == l.name) {
            return Err(RerunLogError::DuplicateLane(l.name.clone()));
        }
    }
    Ok(())
}

impl RerunSink {
    /// A sink on an existing stream (any of Rerun's sinks: memory, file, gRPC, several).
    /// Sends the blueprint (if asked) and the static parts.
    pub fn new(
        rec: RecordingStream,
        lanes: Vec<LaneSpec>,
        opts: SinkOptions,
    ) -> Result<Self, RerunLogError> {
        validate_lanes(&lanes)?;
        opts.validate()?;
        let period_ns = opts.spatial_hz.map(|hz| ((1e9 / hz).round() as i64).max(1));
        let sink = Self {
            lanes: lanes
                .into_iter()
                .map(|spec| Lane {
                    paths: Paths::new(&spec.name),
                    spec,
                    last_slot: None,
                    last_q: None,
                    status: Degeneracy::Regular,
                    episode: 0,
                    series: Default::default(),
                    spatial: SpatialColumns::default(),
                    robot: RobotColumns::default(),
                })
                .collect(),
            rec,
            opts,
            start_ns: None,
            period_ns,
            events: path(&["events"]),
        };
        if sink.opts.blueprint {
            let specs: Vec<LaneSpec> = sink.lanes.iter().map(|l| l.spec.clone()).collect();
            blueprint::blueprint(&specs)
                .send(&sink.rec, rerun::blueprint::BlueprintActivation::default())?;
        }
        sink.log_static()?;
        Ok(sink)
    }

    /// A sink writing the `.rrd` file `path`.
    pub fn save(
        path: impl AsRef<Path>,
        lanes: Vec<LaneSpec>,
        opts: SinkOptions,
    ) -> Result<Self, RerunLogError> {
        validate_lanes(&lanes)?;
        opts.validate()?;
        let rec = RecordingStreamBuilder::new(APP_ID).save(path.as_ref())?;
        Self::new(rec, lanes, opts)
    }

    /// A sink streaming to a viewer or receiver at `url`
    /// (`rerun+http://HOST:PORT/proxy`).
    pub fn connect(
        url: &str,
        lanes: Vec<LaneSpec>,
        opts: SinkOptions,
    ) -> Result<Self, RerunLogError> {
        validate_lanes(&lanes)?;
        opts.validate()?;
        let rec = RecordingStreamBuilder::new(APP_ID).connect_grpc_opts(url)?;
        Self::new(rec, lanes, opts)
    }

    /// A sink streaming to a newly spawned viewer (the `rerun` executable on the PATH, as
    /// installed by `pip install rerun-sdk`), or to one already listening on its port.
    pub fn spawn(lanes: Vec<LaneSpec>, opts: SinkOptions) -> Result<Self, RerunLogError> {
        validate_lanes(&lanes)?;
        opts.validate()?;
        let rec = RecordingStreamBuilder::new(APP_ID).spawn()?;
        Self::new(rec, lanes, opts)
    }

    /// The underlying stream (to log more, or to add sinks).
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// The lanes, in index order.
    pub fn lanes(&self) -> impl Iterator<Item = &LaneSpec> {
        self.lanes.iter().map(|l| &l.spec)
    }

    fn log_static(&self) -> Result<(), RerunLogError> {
        let rec = &self.rec;
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        rec.log_static(
            "ball/boundary",
            &rerun::Ellipsoids3D::from_half_sizes([[std::f32::consts::PI; 3]])
                .with_colors([rgba(style::BALL)])
                .with_fill_mode(rerun::FillMode::MajorWireframe)
                .with_line_radii([rerun::Radius::new_ui_points(0.5)]),
        )?;
        let shapes = shapes::model_link_shapes(&self.opts.model);
        let base = shapes::model_base_strips(&self.opts.model);
        for lane in &self.lanes {
            let p = &lane.paths;
            let color = rgba(style::method_color(lane.spec.method));
            rec.log_static(
                p.base.clone(),
                &rerun::LineStrips3D::new(
                    base.iter()
                        .map(|st| rerun::LineStrip3D::from_iter(st.iter().map(f32x3))),
                )
                .with_colors([rgba(style::JOINT)])
                .with_radii([rerun::Radius::new_ui_points(3.0)]),
            )?;
            for (j, s) in shapes.iter().enumerate() {
                let strips = s
                    .strips
                    .iter()
                    .map(|st| rerun::LineStrip3D::from_iter(st.iter().map(f32x3)));
                rec.log_static(
                    p.links[j].join(&path(&["arm"])),
                    &rerun::LineStrips3D::new(strips)
                        .with_colors([color])
                        .with_radii([rerun::Radius::new_ui_points(4.0)]),
                )?;
                let a = s.joint_axis * s.axle_half;
                rec.log_static(
                    p.links[j].join(&path(&["axle"])),
                    &rerun::Arrows3D::from_vectors([f32x3(&(2.0 * a))])
                        .with_origins([f32x3(&(s.joint_pos - a))])
                        .with_colors([rgba(style::JOINT)])
                        .with_radii([rerun::Radius::new_ui_points(2.0)]),
                )?;
            }
            for fp in [&p.master, &p.slave, &p.slave_desired] {
                rec.log_static(fp.clone(), &rerun::TransformAxes3D::new(TRIAD_LEN))?;
            }
            rec.log_static(
                p.kappa.clone(),
                &rerun::Arrows3D::update_fields()
                    .with_colors([rgba(style::CURVE)])
                    .with_radii([rerun::Radius::new_ui_points(3.0)]),
            )?;
            for (pp, c) in [
                (&p.log_m, style::MASTER),
                (&p.log_s, style::SLAVE),
                (&p.log_sd, style::DESIRED),
            ] {
                rec.log_static(
                    pp.clone(),
                    &rerun::Points3D::update_fields()
                        .with_colors([rgba(c)])
                        .with_radii([rerun::Radius::new_ui_points(5.0)]),
                )?;
            }
            for (pp, c) in [
                (&p.gamma, style::CURVE),
                (&p.gamma_perp, style::PERPENDICULAR),
            ] {
                rec.log_static(
                    pp.clone(),
                    &rerun::LineStrips3D::update_fields()
                        .with_colors([rgba(c)])
                        .with_radii([rerun::Radius::new_ui_points(1.5)]),
                )?;
            }
            for (k, plot) in Plot::ALL.iter().enumerate() {
                let (names, colors, width) = plot.series(lane.spec.method);
                rec.log_static(
                    p.plots[k].clone(),
                    &rerun::SeriesLines::new()
                        .with_names(names)
                        .with_colors(colors.into_iter().map(rgba))
                        .with_widths([width]),
                )?;
            }
        }
        Ok(())
    }

    fn stamp_cell(&self, stamp_ns: i64) -> TimeCell {
        match self.opts.stamp {
            StampKind::Timestamp => TimeCell::from_timestamp_nanos_since_epoch(stamp_ns),
            StampKind::Duration => TimeCell::from_duration_nanos(stamp_ns),
        }
    }

    fn set_time(&self, stamp_ns: i64, sim_ns: i64) {
        self.rec.set_time("stamp", self.stamp_cell(stamp_ns));
        self.rec
            .set_time("sim_time", TimeCell::from_duration_nanos(sim_ns));
    }

    fn time_columns(&self, stamp: &[i64], sim: &[i64]) -> [TimeColumn; 2] {
        let s = stamp.iter().copied();
        [
            match self.opts.stamp {
                StampKind::Timestamp => TimeColumn::new_timestamp_nanos_since_epoch("stamp", s),
                StampKind::Duration => TimeColumn::new_duration_nanos("stamp", s),
            },
            TimeColumn::new_duration_nanos("sim_time", sim.iter().copied()),
        ]
    }

    fn sim_of(&mut self, stamp_ns: i64) -> i64 {
        let start = *self.start_ns.get_or_insert(stamp_ns);
        stamp_ns.saturating_sub(start)
    }

    /// Log one lane's step. `stamp_ns` is the master sample's stamp (see [`StampKind`]).
    pub fn log_step(
        &mut self,
        lane: usize,
        stamp_ns: i64,
        rec: &StepRecord,
    ) -> Result<(), RerunLogError> {
        let lanes = self.lanes.len();
        if lane >= lanes {
            return Err(RerunLogError::NoSuchLane { index: lane, lanes });
        }
        let sim = self.sim_of(stamp_ns);
        let spatial = {
            let l = &mut self.lanes[lane];
            let slot = match self.period_ns {
                Some(p) => sim.div_euclid(p),
                None => sim,
            };
            let due = self.period_ns.is_none() || l.last_slot != Some(slot);
            if due {
                l.last_slot = Some(slot);
            }
            due
        };
        let moved = spatial && self.lanes[lane].last_q != Some(rec.q);
        let row = spatial.then(|| self.spatial_row(rec));
        match self.opts.mode {
            LogMode::PerStep => {
                self.set_time(stamp_ns, sim);
                let p = &self.lanes[lane].paths;
                for (k, plot) in Plot::ALL.iter().enumerate() {
                    if let Some(v) = plot.value(rec) {
                        self.rec.log(
                            p.plots[k].clone(),
                            &rerun::Scalars::new(v[..plot.width()].iter().copied()),
                        )?;
                    }
                }
                if let Some(row) = row {
                    self.log_spatial_row(lane, &row)?;
                }
                if moved {
                    self.log_links(lane, &rec.q)?;
                }
            }
            LogMode::Buffered { chunk_rows } => {
                let l = &mut self.lanes[lane];
                for (k, plot) in Plot::ALL.iter().enumerate() {
                    if let Some(v) = plot.value(rec) {
                        let s = &mut l.series[k];
                        s.stamp.push(stamp_ns);
                        s.sim.push(sim);
                        s.values.extend_from_slice(&v[..plot.width()]);
                    }
                }
                if let Some(row) = row {
                    push_spatial(&mut l.spatial, stamp_ns, sim, row);
                }
                if moved {
                    let poses = shapes::link_poses(&self.opts.model, &rec.q);
                    let r = &mut l.robot;
                    r.stamp.push(stamp_ns);
                    r.sim.push(sim);
                    for (j, pose) in poses.iter().enumerate() {
                        r.links[j].push((f32x3(&pose.p), f32xyzw(&pose.r)));
                    }
                }
                if l.series[0].stamp.len() >= chunk_rows {
                    self.flush_lane(lane)?;
                }
            }
        }
        if moved {
            self.lanes[lane].last_q = Some(rec.q);
        }
        self.track_status(lane, stamp_ns, sim, rec)
    }

    /// Log a text entry on `events` (clutch, errors, anything the caller reports).
    pub fn log_event(
        &mut self,
        stamp_ns: i64,
        text: &str,
        level: EventLevel,
    ) -> Result<(), RerunLogError> {
        let sim = self.sim_of(stamp_ns);
        self.set_time(stamp_ns, sim);
        self.rec.log(
            self.events.clone(),
            &rerun::TextLog::new(text).with_level(level.rerun()),
        )?;
        Ok(())
    }

    /// A `TextLog` on `events/<lane>` where the degeneracy status changes: entering a
    /// non-regular status (with the margin), and back to regular (with the episode's
    /// length), so that a long degenerate stretch is two entries, not one per sample.
    fn track_status(
        &mut self,
        lane: usize,
        stamp_ns: i64,
        sim: i64,
        rec: &StepRecord,
    ) -> Result<(), RerunLogError> {
        let l = &mut self.lanes[lane];
        let was = l.status;
        if rec.status != Degeneracy::Regular {
            l.episode += 1;
        }
        if rec.status == was {
            return Ok(());
        }
        l.status = rec.status;
        let name = &l.spec.name;
        let margin = rec
            .degenerate_margin
            .map(|m| format!(", margin {m:.3e} rad"))
            .unwrap_or_default();
        let (text, level) = match rec.status {
            Degeneracy::Regular => {
                let t = format!("{name}: regular again after {} samples", l.episode);
                l.episode = 0;
                (t, EventLevel::Info)
            }
            Degeneracy::NearDegenerate => {
                (format!("{name}: near-degenerate{margin}"), EventLevel::Warn)
            }
            Degeneracy::Degenerate => (format!("{name}: degenerate{margin}"), EventLevel::Warn),
        };
        let path = l.paths.events.clone();
        self.set_time(stamp_ns, sim);
        self.rec
            .log(path, &rerun::TextLog::new(text).with_level(level.rerun()))?;
        Ok(())
    }

    fn spatial_row(&self, r: &StepRecord) -> SpatialRow {
        let kw = r.r_s * r.kappa.into_inner();
        let curves = shapes::ball_curves(&r.r_m, &r.r_s, &r.kappa, &self.opts.fop, r.theta_min);
        SpatialRow {
            frames: [
                (f32x3(&r.p_m), f32xyzw(&r.r_m)),
                (f32x3(&r.p_s), f32xyzw(&r.r_s)),
                (f32x3(&r.p_sd), f32xyzw(&r.r_sd)),
            ],
            kappa_origin: f32x3(&(r.p_s - 0.06 * kw)),
            kappa_vector: f32x3(&(0.26 * kw)),
            points: [
                f32x3(&so3::log(&r.r_m)),
                f32x3(&so3::log(&r.r_s)),
                f32x3(&so3::log(&r.r_sd)),
            ],
            gamma: strips(&curves.gamma),
            perp: strips(&curves.perpendicular),
        }
    }

    fn log_spatial_row(&self, lane: usize, row: &SpatialRow) -> Result<(), RerunLogError> {
        let p = &self.lanes[lane].paths;
        let rec = &self.rec;
        for (fp, (t, q)) in [&p.master, &p.slave, &p.slave_desired]
            .into_iter()
            .zip(&row.frames)
        {
            rec.log(
                fp.clone(),
                &rerun::Transform3D::update_fields()
                    .with_translation(*t)
                    .with_quaternion(rerun::Quaternion::from_xyzw(*q)),
            )?;
        }
        rec.log(
            p.kappa.clone(),
            &rerun::Arrows3D::update_fields()
                .with_vectors([row.kappa_vector])
                .with_origins([row.kappa_origin]),
        )?;
        for (pp, v) in [&p.log_m, &p.log_s, &p.log_sd].into_iter().zip(&row.points) {
            rec.log(
                pp.clone(),
                &rerun::Points3D::update_fields().with_positions([*v]),
            )?;
        }
        for (pp, c) in [(&p.gamma, &row.gamma), (&p.gamma_perp, &row.perp)] {
            rec.log(
                pp.clone(),
                &rerun::LineStrips3D::update_fields().with_strips(
                    c.iter()
                        .map(|s| rerun::LineStrip3D::from_iter(s.iter().copied())),
                ),
            )?;
        }
        Ok(())
    }

    fn log_links(&self, lane: usize, q: &Joints) -> Result<(), RerunLogError> {
        let p = &self.lanes[lane].paths;
        for (j, pose) in shapes::link_poses(&self.opts.model, q).iter().enumerate() {
            self.rec.log(
                p.links[j].clone(),
                &rerun::Transform3D::update_fields()
                    .with_translation(f32x3(&pose.p))
                    .with_quaternion(rerun::Quaternion::from_xyzw(f32xyzw(&pose.r))),
            )?;
        }
        Ok(())
    }

    /// Write one lane's collected columns (buffered mode) and clear them.
    fn flush_lane(&mut self, lane: usize) -> Result<(), RerunLogError> {
        let result = self
            .write_series(lane)
            .and_then(|()| self.write_spatial(lane))
            .and_then(|()| self.write_robot(lane));
        let l = &mut self.lanes[lane];
        for s in &mut l.series {
            s.clear();
        }
        l.spatial = SpatialColumns::default();
        l.robot = RobotColumns::default();
        result
    }

    fn write_series(&self, lane: usize) -> Result<(), RerunLogError> {
        let l = &self.lanes[lane];
        for (k, plot) in Plot::ALL.iter().enumerate() {
            let s = &l.series[k];
            if s.stamp.is_empty() {
                continue;
            }
            let cols = rerun::Scalars::new(s.values.iter().copied())
                .columns(std::iter::repeat_n(plot.width(), s.stamp.len()))?;
            self.rec.send_columns(
                l.paths.plots[k].clone(),
                self.time_columns(&s.stamp, &s.sim),
                cols,
            )?;
        }
        Ok(())
    }

    fn write_spatial(&self, lane: usize) -> Result<(), RerunLogError> {
        let (sp, p) = (&self.lanes[lane].spatial, &self.lanes[lane].paths);
        if sp.stamp.is_empty() {
            return Ok(());
        }
        let rec = &self.rec;
        let times = || self.time_columns(&sp.stamp, &sp.sim);
        for (fp, f) in [&p.master, &p.slave, &p.slave_desired]
            .into_iter()
            .zip(&sp.frames)
        {
            rec.send_columns(fp.clone(), times(), f.columns()?)?;
        }
        let cols = rerun::Arrows3D::update_fields()
            .with_vectors(sp.kappa_vector.iter().copied())
            .with_origins(sp.kappa_origin.iter().copied())
            .columns_of_unit_batches()?;
        rec.send_columns(p.kappa.clone(), times(), cols)?;
        for (pp, v) in [&p.log_m, &p.log_s, &p.log_sd].into_iter().zip(&sp.points) {
            let cols = rerun::Points3D::update_fields()
                .with_positions(v.iter().copied())
                .columns_of_unit_batches()?;
            rec.send_columns(pp.clone(), times(), cols)?;
        }
        for (pp, c, rows) in [
            (&p.gamma, &sp.gamma, &sp.gamma_rows),
            (&p.gamma_perp, &sp.perp, &sp.perp_rows),
        ] {
            let cols = rerun::LineStrips3D::update_fields()
                .with_strips(
                    c.iter()
                        .map(|s| rerun::LineStrip3D::from_iter(s.iter().copied())),
                )
                .columns(rows.iter().copied())?;
            rec.send_columns(pp.clone(), times(), cols)?;
        }
        Ok(())
    }

    fn write_robot(&self, lane: usize) -> Result<(), RerunLogError> {
        let (r, p) = (&self.lanes[lane].robot, &self.lanes[lane].paths);
        if r.stamp.is_empty() {
            return Ok(());
        }
        for (j, f) in r.links.iter().enumerate() {
            self.rec.send_columns(
                p.links[j].clone(),
                self.time_columns(&r.stamp, &r.sim),
                f.columns()?,
            )?;
        }
        Ok(())
    }

    /// Write what the buffered mode has collected (a no-op in per-step mode); the stream
    /// sends it on in the background.
    pub fn flush(&mut self) -> Result<(), RerunLogError> {
        for lane in 0..self.lanes.len() {
            self.flush_lane(lane)?;
        }
        Ok(())
    }

    /// Flush and wait (at most [`SinkOptions::flush_timeout`]) until the data has reached
    /// the file, viewer or receiver; the file is complete once the sink is dropped.
    pub fn finish(mut self) -> Result<(), RerunLogError> {
        self.flush()?;
        self.rec.flush_with_timeout(self.opts.flush_timeout)?;
        Ok(())
    }
}

fn push_spatial(sp: &mut SpatialColumns, stamp: i64, sim: i64, row: SpatialRow) {
    sp.stamp.push(stamp);
    sp.sim.push(sim);
    for (k, f) in row.frames.into_iter().enumerate() {
        sp.frames[k].push(f);
    }
    sp.kappa_origin.push(row.kappa_origin);
    sp.kappa_vector.push(row.kappa_vector);
    for (k, v) in row.points.into_iter().enumerate() {
        sp.points[k].push(v);
    }
    sp.gamma_rows.push(row.gamma.len());
    sp.gamma.extend(row.gamma);
    sp.perp_rows.push(row.perp.len());
    sp.perp.extend(row.perp);
}

impl Drop for RerunSink {
    /// Whatever is still buffered is written (errors cannot be reported here: call
    /// [`RerunSink::finish`] to see them).
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// The 3D rows a run of `steps` steps `dt_ns` apart gets at `spatial_hz` (the first step
/// of each 1/rate slot of `sim_time`): for checking a recording's row counts.
pub fn spatial_rows(steps: usize, dt_ns: i64, spatial_hz: Option<f64>) -> usize {
    let Some(hz) = spatial_hz else {
        return steps;
    };
    let p = ((1e9 / hz).round() as i64).max(1);
    let mut last = None;
    let mut n = 0;
    for k in 0..steps as i64 {
        let slot = (k * dt_ns).div_euclid(p);
        if last != Some(slot) {
            n += 1;
            last = Some(slot);
        }
    }
    n
}
