//! `loch-ctrl plot`: the pictures of a finished trace, `gait.svg` and `timeline.svg`.
//!
//! [`read`] goes once through a trace (a lockstep or processes demo's, or one `loch-ctrl
//! record --sim-state` made) and gathers its [`Series`]; [`gait_svg`] and [`timeline_svg`]
//! draw them. Time is the messages' log time (one clock in every trace), in seconds from the
//! planner's first status.
//!
//! - From the status (`loch/status`): the walking phases, the desired and the measured ZMP,
//!   the margin of the measured ZMP, the steps, the balance controller's pelvis offset and
//!   the landing controller's ankle corrections.
//! - From the ground truth (`loch/sim/state`, only the simulator's traces have it): the
//!   pelvis, and the true ZMP's margin.
//! - The soles: forward kinematics of the trace's URDF at the measured joints
//!   (`loch/joint_state`), placed by the pelvis in {W}: its position from the ground truth,
//!   its attitude from the trunk gyro (`loch/sensor`) ([`loch_sim::viz::pelvis_from_truth`]).
//!   Without ground truth the pelvis stands where the status plans the base foot
//!   (`base_foot_w_m`, `base_foot_w_rpy_rad`; [`Viz::pelvis_on_foot`]): pelvis and soles are
//!   then estimates. A sole is in contact when its pressure sensors read firm contact as the
//!   landing controller judges it ([`ContactDetector::firm`] with the trace's `[landing]`);
//!   a footprint is where a foot in contact stood in the middle of a double support.
//!
//! Unknown values (NaN, `null` in the trace) are gaps in the lines, never zeros. While reading,
//! each series keeps only its extremes in each of [`COLUMNS`] stretches of the trace's time
//! ([`Decimated`]), so neither the memory nor the pictures grow with the trace's length.
//! Every series is one SVG element with a `data-series` attribute naming it; a line is a
//! `<path>` whose `data-points` counts its points and whose `data-to-px="ax bx ay by"` maps a
//! value to the picture (`px = ax + bx x`, `py = ay + by y`), so a program can read the values
//! back. A trace without a walk (no status, or a planner that stood throughout) is an error
//! ([`NoWalk`]), never an empty picture, and leaves no older picture behind.

use crate::plan::add_footprint;
use anyhow::Context;
use loch_control::{ContactDetector, LandingConfig};
use loch_model::{JOINT_COUNT, Side, SoleModel};
use loch_msg::{PlannerState, WalkKind, WalkParam};
use loch_sim::Floor;
use loch_sim::viz::{Viz, pelvis_from_truth};
use loch_trace::{Record, StatusRecord, TraceReader};
use nalgebra::{Isometry3, Point3};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The top view's file name.
pub const GAIT_SVG: &str = "gait.svg";

/// The time plots' file name.
pub const TIMELINE_SVG: &str = "timeline.svg";

/// Points of a line closer than this on the picture are drawn as one (px).
const THIN_PX: f64 = 0.5;

/// The stretches of time a trace is cut into while reading ([`Decimated`]): about twice the
/// timeline's width in pixels.
pub const COLUMNS: usize = 2000;

/// Samples a double support keeps for its middle one (halved when full).
const DSP_SAMPLES: usize = 64;

/// A point this far off the picture (px) is left out, as a gap: a value far beyond the
/// extents drawn (which fall back to defaults when the values' span is not finite).
const OFF_PICTURE_PX: f64 = 1e6;

/// Options of `loch-ctrl plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The trace (MCAP): a demo's `trace.mcap`, or one `loch-ctrl record` wrote.
    pub trace: PathBuf,
    /// Where to write gait.svg and timeline.svg (default: the trace's directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The floor to draw under the walk: flat, hump, steps, slope or a height-map CSV file,
    /// placed for the trace's step length and width as the demo places it (default: the floor
    /// the trace's summary names; none for a trace without a summary).
    #[arg(long)]
    pub floor: Option<String>,
}

/// A trace with no walk in it: nothing to plot.
#[derive(Debug, thiserror::Error)]
#[error("no walk in {trace}: {why}; nothing to plot{}", also(notes))]
pub struct NoWalk {
    /// The trace.
    pub trace: String,
    /// What the trace holds instead.
    pub why: String,
    /// What else reading it found (a damaged part, a configuration that does not parse).
    pub notes: Vec<String>,
}

/// The notes of a [`NoWalk`] as its message ends.
fn also(notes: &[String]) -> String {
    if notes.is_empty() { String::new() } else { format!(" (also: {})", notes.join("; ")) }
}

/// What the planner was doing, as the timeline shades it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Standing still (phase 0, state standing).
    Standing,
    /// Starting from or stopping to standing (phase 0 while walking or stopping).
    StartStop,
    /// Phase 1 of Table I: double support, base right, the left foot pushing.
    One,
    /// Phase 2: single support on the right foot, the left swinging.
    Two,
    /// Phase 3: double support, base left, the right foot pushing.
    Three,
    /// Phase 4: single support on the left foot, the right swinging.
    Four,
    /// In the safe stop after a fault.
    Fault,
}

impl Stage {
    /// Every stage, in the legend's order.
    pub const ALL: [Stage; 7] =
        [Stage::Standing, Stage::StartStop, Stage::One, Stage::Two, Stage::Three, Stage::Four, Stage::Fault];

    /// The stage of a status: its planner state and phase number (0..=4).
    #[must_use]
    pub fn of(state: PlannerState, phase: u8) -> Stage {
        match (state, phase) {
            (PlannerState::Fault, _) => Stage::Fault,
            (_, 1) => Stage::One,
            (_, 2) => Stage::Two,
            (_, 3) => Stage::Three,
            (_, 4) => Stage::Four,
            (PlannerState::Standing, _) => Stage::Standing,
            _ => Stage::StartStop,
        }
    }

    /// What the legend says.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Stage::Standing => "standing",
            Stage::StartStop => "start / stop (DSP)",
            Stage::One => "1: DSP, base right",
            Stage::Two => "2: SSP on right, left swings",
            Stage::Three => "3: DSP, base left",
            Stage::Four => "4: SSP on left, right swings",
            Stage::Fault => "safe stop",
        }
    }

    /// The `data-phase` attribute of its shading.
    fn key(self) -> &'static str {
        match self {
            Stage::Standing => "standing",
            Stage::StartStop => "start-stop",
            Stage::One => "1",
            Stage::Two => "2",
            Stage::Three => "3",
            Stage::Four => "4",
            Stage::Fault => "fault",
        }
    }

    fn colour(self) -> &'static str {
        match self {
            Stage::Standing => "#f1f1f1",
            Stage::StartStop => "#e2e2e2",
            Stage::One => "#dceaf8",
            Stage::Two => "#b8d3ee",
            Stage::Three => "#f8e5d2",
            Stage::Four => "#efc8a2",
            Stage::Fault => "#f2b0b0",
        }
    }

    /// Its place in [`Stage::ALL`].
    fn index(self) -> usize {
        Stage::ALL.iter().position(|s| *s == self).unwrap_or(0)
    }

    /// Both feet on the floor (as planned).
    #[must_use]
    pub fn double_support(self) -> bool {
        matches!(self, Stage::Standing | Stage::StartStop | Stage::One | Stage::Three)
    }
}

/// Whether a status is part of a walk: the planner does something other than stand, or its
/// steps changed since the trace's first status (`steps_at_start`); a planner that stands
/// after an earlier walk (`steps_done` above 0 throughout) does not walk.
#[must_use]
pub fn walking(state: PlannerState, phase: u8, steps_done: u32, steps_at_start: u32) -> bool {
    state != PlannerState::Standing || phase != 0 || steps_done != steps_at_start
}

/// A stretch of time in one stage (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseSpan {
    /// The stage.
    pub stage: Stage,
    /// Start (s).
    pub t0_s: f64,
    /// End (s).
    pub t1_s: f64,
}

/// Where a foot stood: its sole's corners and centre, x and y in {W} (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Which foot.
    pub side: Side,
    /// Front left, front right, rear right, rear left (m).
    pub corners_w_m: [[f64; 2]; 4],
    /// The sole's centre (m).
    pub centre_w_m: [f64; 2],
}

/// Values over time: `(t_s, value)`; NaN values are unknown.
pub type Timed<T> = Vec<(f64, T)>;

/// What the pictures show of a trace (see the module's documentation for where each comes
/// from). Times in seconds from the first status.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// The trace, as it was named.
    pub trace: String,
    /// What the trace lacks or how it ended, for the pictures' notes.
    pub notes: Vec<String>,
    /// Time of the last status (s).
    pub end_s: f64,
    /// Status messages read.
    pub statuses: usize,
    /// Steps done by the end.
    pub steps_done: u32,
    /// The walking phases.
    pub phases: Vec<PhaseSpan>,
    /// Desired (cart-table) ZMP x, y in {W} (m).
    pub zmp_ref_w_m: Timed<[f64; 2]>,
    /// Measured ZMP x, y in {W} (m).
    pub zmp_meas_w_m: Timed<[f64; 2]>,
    /// Margin of the measured ZMP to the support polygon's edge (m).
    pub margin_m: Timed<f64>,
    /// Margin of the true ZMP (m); empty without ground truth.
    pub truth_margin_m: Timed<f64>,
    /// The pelvis x, y, z in {W} (m): the ground truth's, or an estimate on the planned base
    /// foot when [`Self::pelvis_is_truth`] is false.
    pub pelvis_w_m: Timed<[f64; 3]>,
    /// The pelvis and the soles are placed by the ground truth (else by the planned base
    /// foot).
    pub pelvis_is_truth: bool,
    /// The height of the left and right sole centres in {W} (m).
    pub sole_z_m: Timed<[f64; 2]>,
    /// When each foot (left, right) was in contact: start and end (s).
    pub contact: [Vec<(f64, f64)>; 2],
    /// The contact rule, in words (empty: unknown).
    pub contact_rule: String,
    /// Where the feet stood in double support.
    pub footprints: Vec<Footprint>,
    /// The balance controller's pelvis offset x, y (m); `None` when the trace does not carry
    /// it.
    pub balance_offset_m: Option<Timed<[f64; 2]>>,
    /// The landing controller's ankle corrections Δγ, Δβ (rad); `None` when the trace does not
    /// carry them.
    pub landing_rad: Option<Timed<[f64; 2]>>,
    /// The floor the trace's summary names, placed as the demo places it.
    pub floor: Option<Floor>,
    /// The walk's step length (m), for placing a floor.
    pub step_length_m: f64,
    /// The walk's step width (m), for placing a floor.
    pub step_width_m: f64,
    /// The run's summary, when the trace holds one (lockstep demos).
    pub summary: Option<serde_json::Value>,
    /// Why the robot fell, when the ground truth says it did.
    pub fall: Option<String>,
}

impl Series {
    /// The floor `name` (as the demo's `--floor` takes it), placed for this walk's steps.
    ///
    /// # Errors
    /// A name that is none of the floors and no readable height-map file.
    pub fn floor_named(&self, name: &str) -> anyhow::Result<Floor> {
        Ok(Floor::by_name(name, self.step_length_m, self.step_width_m)?)
    }
}

/// The balance offset (x, y, m) and the landing corrections (Δγ, Δβ, rad) a status carries:
/// the one place that reads them from the status. A value that is not finite (NaN, `null` in
/// the trace: an older trace carries neither) is unknown.
fn controller_outputs(status: &StatusRecord) -> ([f64; 2], [f64; 2]) {
    let known = |v: [f64; 2]| v.map(|x| if x.is_finite() { x } else { f64::NAN });
    (known(status.balance_offset_m), known(status.landing_rad))
}

/// The contact rule of a detector, in words.
#[must_use]
pub fn contact_rule(d: &ContactDetector) -> String {
    let across = if d.load_n > 0.0 {
        format!(", or two opposite at {} N or more carrying {} N together", d.threshold_n, d.load_n)
    } else {
        String::new()
    };
    format!("firm: {} of 4 sensors at {} N or more{across}", d.sensors, d.threshold_n)
}

/// `loch-ctrl plot`: reads the trace, writes both pictures, says where.
///
/// # Errors
/// A trace that cannot be read or holds no walk ([`NoWalk`]), an unknown `--floor`, a
/// directory that cannot be written.
pub fn run(args: &PlotArgs) -> anyhow::Result<String> {
    let dir = match &args.out {
        Some(dir) => dir.clone(),
        None => match args.trace.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        },
    };
    let series = read_for(&args.trace, &dir)?;
    let floor = match &args.floor {
        Some(name) => Some(series.floor_named(name)?),
        None => series.floor.clone(),
    };
    let [gait, timeline] = write(&series, floor.as_ref(), &dir)?;
    Ok(format!(
        "{} and {}: {} steps, {:.2} s, {} status messages",
        gait.display(),
        timeline.display(),
        series.steps_done,
        series.end_s,
        series.statuses
    ))
}

/// Reads `trace` and writes `gait.svg` and `timeline.svg` into `dir` (created if needed),
/// with `floor` under the walk (default: the floor the trace's summary names). Returns both
/// paths.
///
/// # Errors
/// As [`read`], and a directory or file that cannot be written.
pub fn write_pictures(trace: &Path, dir: &Path, floor: Option<&Floor>) -> anyhow::Result<[PathBuf; 2]> {
    let series = read_for(trace, dir)?;
    let floor = floor.cloned().or_else(|| series.floor.clone());
    write(&series, floor.as_ref(), dir)
}

/// [`read`], for pictures in `dir`: a trace without a walk removes the pictures there, so that
/// an older one never looks like this trace's.
fn read_for(trace: &Path, dir: &Path) -> anyhow::Result<Series> {
    read(trace).or_else(|e| {
        if e.downcast_ref::<NoWalk>().is_some() {
            remove_pictures(dir)?;
        }
        Err(e)
    })
}

/// Removes gait.svg and timeline.svg from `dir`, if there.
fn remove_pictures(dir: &Path) -> anyhow::Result<()> {
    for file in [GAIT_SVG, TIMELINE_SVG] {
        let path = dir.join(file);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("removing the older {}", path.display()));
            }
            _ => {}
        }
    }
    Ok(())
}

/// Writes both pictures of `series` into `dir`, the older ones removed first (a picture that
/// cannot be written leaves none).
fn write(series: &Series, floor: Option<&Floor>, dir: &Path) -> anyhow::Result<[PathBuf; 2]> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    remove_pictures(dir)?;
    let gait = dir.join(GAIT_SVG);
    std::fs::write(&gait, gait_svg(series, floor)).with_context(|| format!("writing {}", gait.display()))?;
    let timeline = dir.join(TIMELINE_SVG);
    std::fs::write(&timeline, timeline_svg(series, floor))
        .with_context(|| format!("writing {}", timeline.display()))?;
    Ok([gait, timeline])
}

/// A series of `N` values decimated over time as it is read: the time range `0..span_s` is
/// cut into [`COLUMNS`] columns, and of the samples in a column only those at the smallest and
/// at the largest of each value are kept, in their order. A sample with a value that is not
/// finite is a gap: kept (all NaN) once per column, the samples before it and after it
/// decimated apart. So a series holds at most about `2 N + 1` samples per column, however long
/// the trace.
#[derive(Debug, Clone)]
pub struct Decimated<const N: usize> {
    /// Seconds per column.
    column_s: f64,
    /// The column under way.
    column: Option<usize>,
    /// A gap was kept in the column under way.
    gapped: bool,
    /// Of the samples since the column started or its gap: the one at the smallest and the one
    /// at the largest of each value.
    low: [Option<(f64, [f64; N])>; N],
    high: [Option<(f64, [f64; N])>; N],
    out: Timed<[f64; N]>,
}

impl<const N: usize> Decimated<N> {
    /// For samples at `0..=span_s` (s).
    #[must_use]
    pub fn new(span_s: f64) -> Self {
        let column_s = if span_s.is_finite() && span_s > 0.0 { span_s / COLUMNS as f64 } else { 1.0 };
        Self { column_s, column: None, gapped: false, low: [None; N], high: [None; N], out: Vec::new() }
    }

    /// The next sample, at `t_s` (not before the last).
    pub fn push(&mut self, t_s: f64, v: [f64; N]) {
        let column = (t_s / self.column_s).floor().clamp(0.0, (COLUMNS - 1) as f64) as usize;
        if self.column != Some(column) {
            self.flush();
            self.column = Some(column);
            self.gapped = false;
        }
        if !v.iter().all(|x| x.is_finite()) {
            if !self.gapped {
                self.flush();
                self.out.push((t_s, [f64::NAN; N]));
                self.gapped = true;
            }
            return;
        }
        for k in 0..N {
            if self.low[k].is_none_or(|(_, l)| v[k] < l[k]) {
                self.low[k] = Some((t_s, v));
            }
            if self.high[k].is_none_or(|(_, h)| v[k] > h[k]) {
                self.high[k] = Some((t_s, v));
            }
        }
    }

    /// Keeps the extremes gathered, in time order.
    fn flush(&mut self) {
        let mut kept: Vec<(f64, [f64; N])> =
            self.low.iter_mut().chain(self.high.iter_mut()).filter_map(Option::take).collect();
        kept.sort_by(|a, b| a.0.total_cmp(&b.0));
        kept.dedup_by(|a, b| a.0 == b.0);
        self.out.extend(kept);
    }

    /// The series kept.
    #[must_use]
    pub fn finish(mut self) -> Timed<[f64; N]> {
        self.flush();
        self.out
    }
}

/// When a foot was in contact, as the sensor frames come: spans closer than `merge_s` apart
/// are one (a flicker shorter than a column).
#[derive(Debug, Clone, Default)]
struct ContactSpans {
    merge_s: f64,
    since: Option<f64>,
    spans: Vec<(f64, f64)>,
}

impl ContactSpans {
    fn new(merge_s: f64) -> Self {
        Self { merge_s, ..Self::default() }
    }

    /// In contact (or not) from `t_s` on.
    fn set(&mut self, t_s: f64, on: bool) {
        match (self.since, on) {
            (None, true) => {
                self.since = match self.spans.last() {
                    Some(&(t0, t1)) if t_s - t1 < self.merge_s => {
                        self.spans.pop();
                        Some(t0)
                    }
                    _ => Some(t_s),
                }
            }
            (Some(t0), false) => {
                self.spans.push((t0, t_s));
                self.since = None;
            }
            _ => {}
        }
    }

    /// The spans within `from_s..=to_s`, the one under way ending at `to_s`, times from
    /// `from_s`.
    fn finish(mut self, from_s: f64, to_s: f64) -> Vec<(f64, f64)> {
        if let Some(t0) = self.since {
            self.spans.push((t0, to_s.max(t0)));
        }
        self.spans
            .into_iter()
            .filter(|&(a, b)| b >= from_s && a <= to_s)
            .map(|(a, b)| (a.max(from_s) - from_s, b.min(to_s) - from_s))
            .collect()
    }
}

/// Some of the samples of a double support, for its middle one: every `every`-th, halved when
/// [`DSP_SAMPLES`] are kept.
#[derive(Debug, Clone)]
struct Middle<T> {
    every: usize,
    seen: usize,
    kept: Vec<T>,
}

impl<T: Copy> Middle<T> {
    fn new() -> Self {
        Self { every: 1, seen: 0, kept: Vec::new() }
    }

    fn push(&mut self, v: T) {
        if self.seen.is_multiple_of(self.every) {
            self.kept.push(v);
            if self.kept.len() >= DSP_SAMPLES {
                self.kept = self.kept.iter().copied().step_by(2).collect();
                self.every *= 2;
            }
        }
        self.seen += 1;
    }

    /// The middle sample, and all forgotten.
    fn take(&mut self) -> Option<T> {
        let middle = self.kept.get(self.kept.len() / 2).copied();
        *self = Self::new();
        middle
    }
}

/// A point of a sole (`dx`, `dy` from its centre, in the sole plane) of the foot at
/// `w_from_foot`, in {W}.
fn sole_point(w_from_foot: &Isometry3<f64>, sole: &SoleModel, dx: f64, dy: f64) -> Point3<f64> {
    let c = sole.centre_in_foot_m;
    w_from_foot * Point3::new(c[0] + dx, c[1] + dy, sole.sole_in_foot_m.z)
}

/// The sole of the foot at `w_from_foot` on the floor.
fn footprint(w_from_foot: &Isometry3<f64>, sole: &SoleModel, side: Side) -> Footprint {
    let (a, b) = (sole.length_m / 2.0, sole.width_m / 2.0);
    let corner = |dx, dy| {
        let p = sole_point(w_from_foot, sole, dx, dy);
        [p.x, p.y]
    };
    let c = sole_point(w_from_foot, sole, 0.0, 0.0);
    Footprint {
        side,
        corners_w_m: [corner(a, b), corner(a, -b), corner(-a, -b), corner(-a, b)],
        centre_w_m: [c.x, c.y],
    }
}

/// The robot placed in {W} one way (the ground truth, or the planned base foot): the pelvis,
/// the soles' heights and the footprints.
#[derive(Debug, Clone)]
struct Placed {
    pelvis_w_m: Decimated<3>,
    sole_z_m: Decimated<2>,
    footprints: Vec<Footprint>,
    /// The feet in contact, in the double support under way.
    dsp: Middle<[Option<Footprint>; 2]>,
}

impl Placed {
    fn new(span_s: f64) -> Self {
        Self {
            pelvis_w_m: Decimated::new(span_s),
            sole_z_m: Decimated::new(span_s),
            footprints: Vec::new(),
            dsp: Middle::new(),
        }
    }

    /// At `t_s` the pelvis is at `w_from_pv` (`None`: unknown) and the joints at `q`; the
    /// feet in contact are `firm`, and both feet are planned on the floor if `dsp`.
    #[allow(clippy::too_many_arguments)]
    fn sample(
        &mut self,
        t_s: f64,
        viz: &Viz,
        pelvis_w_m: [f64; 3],
        w_from_pv: Option<Isometry3<f64>>,
        q: Option<&[f64; JOINT_COUNT]>,
        firm: [bool; 2],
        dsp: bool,
    ) {
        self.pelvis_w_m.push(t_s, pelvis_w_m);
        let feet = match (w_from_pv, q) {
            (Some(w_from_pv), Some(q)) => viz.feet(&w_from_pv, q),
            _ => [None, None],
        };
        let soles = viz.soles();
        let z = Side::BOTH.map(|side| {
            feet[side.index()].map_or(f64::NAN, |f| sole_point(&f, &soles[side.index()], 0.0, 0.0).z)
        });
        self.sole_z_m.push(t_s, z);
        if dsp && feet.iter().all(Option::is_some) {
            self.dsp.push(Side::BOTH.map(|side| {
                let k = side.index();
                feet[k].filter(|_| firm[k]).map(|f| footprint(&f, &soles[k], side))
            }));
        }
    }

    /// At the end of a double support: the feet in contact in its middle become footprints.
    fn landed(&mut self) {
        for foot in self.dsp.take().into_iter().flatten().flatten() {
            add_footprint(&mut self.footprints, foot, |f| f.centre_w_m);
        }
    }
}

/// The configuration the trace carries (`loch.toml`); when it has none that parses, the
/// built-in one, with a note of why.
fn trace_config(reader: &TraceReader, notes: &mut Vec<String>) -> loch_config::LochConfig {
    let parsed = match reader.attachment("loch.toml") {
        None => Err("no loch.toml in the trace".to_string()),
        Some(a) => std::str::from_utf8(&a.data)
            .map_err(|e| format!("the trace's loch.toml is not UTF-8 ({e})"))
            .and_then(|text| {
                loch_config::LochConfig::from_toml(text, Path::new("loch.toml"))
                    .map_err(|e| format!("the trace's loch.toml does not parse ({e})"))
            }),
    };
    parsed.unwrap_or_else(|why| {
        notes.push(format!("{why}: the built-in walking parameters and contact rule"));
        loch_config::LochConfig { landing: LandingConfig::default(), ..loch_config::LochConfig::default() }
    })
}

/// Reads what the pictures show from a trace.
///
/// # Errors
/// A trace that cannot be opened, a URDF that does not load, and [`NoWalk`] for a trace
/// without a walk (with the notes of what else was found).
pub fn read(path: &Path) -> anyhow::Result<Series> {
    let reader = TraceReader::open(path)?;
    let name = path.display().to_string();
    let mut s = Series { trace: name.clone(), ..Series::default() };
    let urdf = match reader.attachment("loch.urdf") {
        Some(a) => String::from_utf8(a.data.clone())
            .map_err(|_| anyhow::anyhow!("{name}: the attachment loch.urdf is not UTF-8"))?,
        None => {
            s.notes.push("no loch.urdf in the trace: the soles of the nominal model".into());
            loch_model::NOMINAL_URDF.to_string()
        }
    };
    let viz = Viz::from_urdf_str(&urdf, "loch.urdf").with_context(|| format!("the robot model in {name}"))?;
    let config = trace_config(&reader, &mut s.notes);
    let landing = config.landing;
    let detector =
        ContactDetector::new(landing.contact_threshold_n, landing.contact_sensors, landing.contact_load_n, 1);
    s.contact_rule = contact_rule(&detector);
    s.step_length_m = config.walk.params.step_length_m;
    s.step_width_m = config.walk.params.step_width_m;
    s.summary = reader
        .metadata()
        .iter()
        .find(|m| m.name == "summary")
        .and_then(|m| m.entries.get("json"))
        .and_then(|json| serde_json::from_str(json).ok());
    // Every time in seconds from the trace's first message; the range is known before the
    // messages are read, so each series is decimated as it comes.
    let (first_ns, last_ns) = reader.log_time_range().unwrap_or((0, 0));
    let secs = |ns: u64| ns.saturating_sub(first_ns) as f64 * 1e-9;
    let span_s = secs(last_ns);
    let column_s = span_s / COLUMNS as f64;

    // The newest of each input, as the messages come.
    let mut q: Option<[f64; JOINT_COUNT]> = None;
    let mut rpy: Option<[f64; 3]> = None;
    let mut firm = [false; 2];
    let mut stage: Option<Stage> = None;
    let mut base: Option<(loch_msg::Side, [f64; 3], [f64; 3])> = None;
    let (mut walked, mut steps_at_start) = (false, None);
    let mut first_status_s = None;
    let mut zmp_ref = Decimated::new(span_s);
    let mut zmp_meas = Decimated::new(span_s);
    let mut margin = Decimated::new(span_s);
    let mut truth_margin = Decimated::new(span_s);
    let mut offsets = Decimated::new(span_s);
    let mut landings = Decimated::new(span_s);
    let mut any_outputs = false;
    let mut contact = [ContactSpans::new(column_s), ContactSpans::new(column_s)];
    let (mut truth, mut estimate) = (Placed::new(span_s), Placed::new(span_s));
    let mut messages = reader.messages()?;
    for m in messages.by_ref() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                s.notes.push(format!("read up to a damaged part: {e}"));
                break;
            }
        };
        let t = secs(m.log_time_ns);
        match &m.record {
            Record::Status(st) => {
                let now = Stage::of(st.state, st.phase);
                if stage != Some(now) {
                    truth.landed();
                    estimate.landed();
                    if let Some(last) = s.phases.last_mut() {
                        last.t1_s = t;
                    }
                    s.phases.push(PhaseSpan { stage: now, t0_s: t, t1_s: t });
                    stage = Some(now);
                } else if let Some(last) = s.phases.last_mut() {
                    last.t1_s = t;
                }
                let at_start = *steps_at_start.get_or_insert(st.steps_done);
                walked |= walking(st.state, st.phase, st.steps_done, at_start);
                first_status_s.get_or_insert(t);
                s.end_s = t;
                s.statuses += 1;
                s.steps_done = s.steps_done.max(st.steps_done);
                base = Some((st.base_foot, st.base_foot_w_m, st.base_foot_w_rpy_rad));
                zmp_ref.push(t, st.zmp_ref_w_m);
                zmp_meas.push(t, st.zmp_meas_w_m);
                margin.push(t, [st.zmp_margin_m]);
                let (offset, correction) = controller_outputs(st);
                any_outputs |= offset.iter().chain(&correction).any(|v| v.is_finite());
                offsets.push(t, offset);
                landings.push(t, correction);
            }
            Record::SimState(sim) => {
                s.pelvis_is_truth = true;
                if sim.fallen {
                    s.fall = Some(sim.fall.clone().unwrap_or_else(|| "no reason given".into()));
                }
                truth_margin.push(t, [sim.zmp_margin_m]);
                let w_from_pv = rpy.map(|rpy| pelvis_from_truth(sim.pelvis_w_m, rpy));
                let dsp = stage.is_some_and(Stage::double_support);
                truth.sample(t, &viz, sim.pelvis_w_m, w_from_pv, q.as_ref(), firm, dsp);
            }
            Record::Sensor(sensor) => {
                firm = [sensor.sole_left_n, sensor.sole_right_n].map(|sole_n| detector.firm(&sole_n));
                for side in Side::BOTH {
                    contact[side.index()].set(t, firm[side.index()]);
                }
                rpy = Some(sensor.gyro_rpy_w_rad).filter(|a| a.iter().all(|v| v.is_finite()));
            }
            Record::JointState(joints) => {
                // Positions count once every drive has reported one (a drive without a
                // statusword yet reads 0).
                let reported = joints.drive_state.is_none_or(|states| {
                    states.iter().all(|&code| code != loch_msg::DriveStateCode::Unknown.code())
                });
                q = Some(joints.q_rad).filter(|a| reported && a.iter().all(|v| v.is_finite()));
                if !s.pelvis_is_truth {
                    let w_from_pv = base
                        .zip(q.as_ref())
                        .and_then(|((side, at, turn), q)| viz.pelvis_on_foot(side, at, turn, q))
                        .filter(|p| p.translation.vector.iter().all(|v| v.is_finite()));
                    let pelvis = w_from_pv.map_or([f64::NAN; 3], |p| p.translation.vector.into());
                    let dsp = stage.is_some_and(Stage::double_support);
                    estimate.sample(t, &viz, pelvis, w_from_pv, q.as_ref(), firm, dsp);
                }
            }
            Record::Walk(walk) if matches!(walk.action, WalkKind::Walk | WalkKind::SetParams) => {
                let given = |p: WalkParam| Some(walk.params.get(p)).filter(|v| v.is_finite());
                s.step_length_m = given(WalkParam::StepLengthM).unwrap_or(s.step_length_m);
                s.step_width_m = given(WalkParam::StepWidthM).unwrap_or(s.step_width_m);
            }
            _ => {}
        }
    }
    if let Some(end) = messages.end().filter(|e| !e.is_complete()) {
        s.notes.push(format!("the trace is {end}"));
    }
    if s.statuses == 0 {
        let why = "it holds no planner status (loch/status)".to_string();
        return Err(NoWalk { trace: name, why, notes: s.notes }.into());
    }
    if !walked {
        let why = format!(
            "the planner stood throughout its {} status messages (phase 0, steps done unchanged at {})",
            s.statuses, s.steps_done
        );
        return Err(NoWalk { trace: name, why, notes: s.notes }.into());
    }
    truth.landed();
    estimate.landed();
    let placed = if s.pelvis_is_truth {
        truth
    } else {
        s.notes.push(
            "no ground truth (loch/sim/state): pelvis, soles and footprints are estimates, the pelvis \
             where the status plans the base foot"
                .into(),
        );
        estimate
    };
    s.pelvis_w_m = placed.pelvis_w_m.finish();
    s.sole_z_m = placed.sole_z_m.finish();
    s.footprints = placed.footprints;
    if !s.pelvis_w_m.iter().any(|(_, p)| p.iter().all(|v| v.is_finite())) {
        s.notes.push(
            "the pelvis is nowhere known (no joint states, or no planned base foot in the status)".into(),
        );
    }
    s.zmp_ref_w_m = zmp_ref.finish();
    s.zmp_meas_w_m = zmp_meas.finish();
    s.margin_m = margin.finish().into_iter().map(|(t, [m])| (t, m)).collect();
    s.truth_margin_m = truth_margin.finish().into_iter().map(|(t, [m])| (t, m)).collect();
    if any_outputs {
        (s.balance_offset_m, s.landing_rad) = (Some(offsets.finish()), Some(landings.finish()));
    }
    // Times from the first status; what came before it is left out.
    let t0 = first_status_s.unwrap_or(0.0);
    let last = s.end_s;
    s.end_s -= t0;
    let end = s.end_s;
    fn from<T>(v: &mut Timed<T>, t0: f64, end: f64) {
        v.retain(|(t, _)| *t >= t0 && *t - t0 <= end);
        for (t, _) in v.iter_mut() {
            *t -= t0;
        }
    }
    from(&mut s.zmp_ref_w_m, t0, end);
    from(&mut s.zmp_meas_w_m, t0, end);
    from(&mut s.margin_m, t0, end);
    from(&mut s.truth_margin_m, t0, end);
    from(&mut s.pelvis_w_m, t0, end);
    from(&mut s.sole_z_m, t0, end);
    for v in [&mut s.balance_offset_m, &mut s.landing_rad].into_iter().flatten() {
        from(v, t0, end);
    }
    for span in &mut s.phases {
        span.t0_s -= t0;
        span.t1_s -= t0;
    }
    s.contact = contact.map(|c| c.finish(t0, last));
    s.floor = match s.summary.as_ref().and_then(|j| j["floor"].as_str()) {
        Some(floor) if Floor::NAMES.contains(&floor) => match s.floor_named(floor) {
            Ok(floor) => Some(floor),
            Err(e) => {
                s.notes.push(format!("the floor `{floor}`: {e}"));
                None
            }
        },
        Some(other) => {
            s.notes.push(format!("the floor `{other}` is not in the trace (plot --floor FILE)"));
            None
        }
        None => None,
    };
    Ok(s)
}

// ---------------------------------------------------------------------------------------
// Drawing.

/// Tick values in `lo..=hi` at a step of 1, 2 or 5 times a power of ten, about `target` of
/// them; and the step. None for a range that is empty, or whose ends, span or step is not a
/// finite (normal) number.
#[must_use]
pub fn ticks(lo: f64, hi: f64, target: usize) -> Option<(Vec<f64>, f64)> {
    let span = hi - lo;
    if !(lo.is_finite() && hi.is_finite() && span.is_finite()) || span <= 0.0 {
        return None;
    }
    let target = target.max(1);
    let raw = span / target as f64;
    if !raw.is_normal() {
        return None;
    }
    // m 10^e, exactly as the decimal number it is (divided, not multiplied, for e < 0); a
    // normal `raw` has |e| <= 308.
    let scaled = |m: f64, e: i32| if e < 0 { m / 10f64.powi(-e) } else { m * 10f64.powi(e) };
    let e = raw.log10().floor() as i32;
    let (m, e) = [(1.0, e), (2.0, e), (5.0, e), (1.0, e + 1)]
        .into_iter()
        .find(|&(m, e)| scaled(m, e) >= raw * (1.0 - 1e-9))?;
    let step = scaled(m, e);
    if !step.is_normal() {
        return None;
    }
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    let count = last - first + 1.0;
    if !(count.is_finite() && count <= (2 * target + 2) as f64) {
        return None;
    }
    let values = (0..count.max(0.0) as usize).map(|k| scaled((first + k as f64) * m, e)).collect();
    Some((values, step))
}

/// A tick's text: as many decimals as the step needs, never "-0".
#[must_use]
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = (-(step.log10() + 1e-9).floor()).clamp(0.0, 17.0) as usize;
    let text = format!("{v:.decimals$}");
    if text.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

/// Drops points closer than `min_px` to the last one kept (keeping the last of each run);
/// a non-finite point is a gap, kept once between runs.
#[must_use]
pub fn thin(points: &[(f64, f64)], min_px: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    let mut pending: Option<(f64, f64)> = None;
    for &(x, y) in points {
        let finite = x.is_finite() && y.is_finite();
        let last = out.last().copied();
        if !finite {
            if let Some(p) = pending.take() {
                out.push(p);
            }
            if last.is_some_and(|(x, y)| x.is_finite() && y.is_finite()) {
                out.push((f64::NAN, f64::NAN));
            }
            continue;
        }
        match last {
            Some((lx, ly)) if lx.is_finite() && ly.is_finite() && (x - lx).hypot(y - ly) < min_px => {
                pending = Some((x, y));
            }
            _ => {
                out.push((x, y));
                pending = None;
            }
        }
    }
    if let Some(p) = pending {
        out.push(p);
    }
    if out.last().is_some_and(|(x, _)| !x.is_finite()) {
        out.pop();
    }
    out
}

/// The `d` of a path through the points (px), a new move after each gap; and the points.
#[must_use]
pub fn path_d(points: &[(f64, f64)]) -> (String, usize) {
    let mut d = String::new();
    let (mut n, mut pen_down) = (0, false);
    for &(x, y) in points {
        if !(x.is_finite() && y.is_finite()) {
            pen_down = false;
            continue;
        }
        if !d.is_empty() {
            d.push(' ');
        }
        let _ = write!(d, "{}{x:.2},{y:.2}", if pen_down { 'L' } else { 'M' });
        pen_down = true;
        n += 1;
    }
    (d, n)
}

/// Text for SVG: the markup characters as entities, and the characters XML forbids (the
/// control characters but tab, line feed and carriage return; U+FFFE, U+FFFF) as U+FFFD.
fn esc(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\t' | '\n' | '\r' => out.push(c),
            '\u{0}'..='\u{1f}' | '\u{fffe}' | '\u{ffff}' => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

/// Values to picture: `px = ax + bx x`, `py = ay + by y`.
#[derive(Debug, Clone, Copy)]
struct Map {
    ax: f64,
    bx: f64,
    ay: f64,
    by: f64,
}

impl Map {
    /// `x0..x1` onto `left..right`, `y0..y1` onto `bottom..top`.
    fn new(
        (x0, x1): (f64, f64),
        (left, right): (f64, f64),
        (y0, y1): (f64, f64),
        (bottom, top): (f64, f64),
    ) -> Self {
        let bx = (right - left) / (x1 - x0);
        let by = (top - bottom) / (y1 - y0);
        Map { ax: left - bx * x0, bx, ay: bottom - by * y0, by }
    }

    fn x(&self, x: f64) -> f64 {
        self.ax + self.bx * x
    }

    fn y(&self, y: f64) -> f64 {
        self.ay + self.by * y
    }

    fn attr(&self) -> String {
        format!(r#" data-to-px="{:?} {:?} {:?} {:?}""#, self.ax, self.bx, self.ay, self.by)
    }
}

/// A line of a plot.
struct Line<'a> {
    /// Its `data-series` name.
    name: &'a str,
    /// What the legend says.
    label: String,
    colour: &'a str,
    dash: Option<&'a str>,
    width: f64,
    points: Vec<(f64, f64)>,
}

/// Whether a point (px) is on the picture or near enough to draw.
fn drawable(x: f64, y: f64) -> bool {
    x.abs() < OFF_PICTURE_PX && y.abs() < OFF_PICTURE_PX
}

/// Writes `line` as a path through its points (a point far off the picture is a gap).
fn draw_line(s: &mut String, line: &Line, map: &Map) {
    let px: Vec<(f64, f64)> = line
        .points
        .iter()
        .map(|&(x, y)| (map.x(x), map.y(y)))
        .map(|(x, y)| if drawable(x, y) { (x, y) } else { (f64::NAN, f64::NAN) })
        .collect();
    let (d, n) = path_d(&thin(&px, THIN_PX));
    let dash = line.dash.map(|d| format!(r#" stroke-dasharray="{d}""#)).unwrap_or_default();
    let _ = writeln!(
        s,
        r#"<path data-series="{}" data-points="{n}"{} d="{d}" fill="none" stroke="{}" stroke-width="{}"{dash} stroke-linejoin="round"/>"#,
        line.name,
        map.attr(),
        line.colour,
        line.width
    );
}

/// A legend entry with a line swatch at (x, y).
fn legend_line(s: &mut String, x: f64, y: f64, line: &Line) {
    let dash = line.dash.map(|d| format!(r#" stroke-dasharray="{d}""#)).unwrap_or_default();
    let _ = writeln!(
        s,
        r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{}" stroke-width="{}"{dash}/><text x="{:.1}" y="{:.1}" font-size="13">{}</text>"#,
        x + 28.0,
        line.colour,
        line.width.max(2.0),
        x + 34.0,
        y + 4.5,
        esc(&line.label)
    );
}

/// A legend entry with a filled box at (x, y).
fn legend_box(s: &mut String, x: f64, y: f64, fill: &str, stroke: &str, label: &str) {
    let _ = writeln!(
        s,
        r#"<rect x="{x:.1}" y="{:.1}" width="28" height="12" fill="{fill}" stroke="{stroke}"/><text x="{:.1}" y="{:.1}" font-size="13">{}</text>"#,
        y - 6.0,
        x + 34.0,
        y + 4.5,
        esc(label)
    );
}

/// The smallest and largest finite value.
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |r, v| match r {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// A floor's features in words.
fn floor_label(floor: &Floor) -> String {
    match floor {
        Floor::Flat => "flat floor".into(),
        Floor::Hump { height_m, roll_slope, pitch_slope, .. } => format!(
            "hump {:.1} cm, top tilted {:.1}° sideways, {:.1}° forwards",
            height_m * 100.0,
            roll_slope.atan().to_degrees(),
            pitch_slope.atan().to_degrees()
        ),
        Floor::Steps { rise_m, count, run_m, .. } => {
            format!("{count} steps up of {:.1} cm, {:.2} m deep", rise_m * 100.0, run_m)
        }
        Floor::Slope { x0_m, angle_rad } => format!("slope {:.1}° from x = {x0_m} m", angle_rad.to_degrees()),
        Floor::HeightMap { heights_m, .. } => {
            let top = range(heights_m.iter().flatten().copied()).map_or(0.0, |r| r.1);
            format!("height map, up to {:.1} cm", top * 100.0)
        }
    }
}

const FLOOR_FILL: &str = "#c9a56b";
const PELVIS: &str = "#1f4fd1";
// The ZMPs in the colours of the 3D view (loch-sim's viz) and the Foxglove layout: the desired
// one green, the measured one red.
const ZMP_REF: &str = "#1b8a3a";
const ZMP_MEAS: &str = "#d1321f";
const LEFT: &str = "#1f77b4";
const RIGHT: &str = "#e07b00";

/// The top view: axes in metres, the floor's features, the landed footprints, the planned
/// and the measured ZMP, the pelvis path, and a legend naming each.
#[must_use]
pub fn gait_svg(series: &Series, floor: Option<&Floor>) -> String {
    let xy = |v: &Timed<[f64; 2]>| v.iter().map(|(_, p)| (p[0], p[1])).collect::<Vec<_>>();
    let zmp_ref = xy(&series.zmp_ref_w_m);
    let zmp_meas = xy(&series.zmp_meas_w_m);
    let pelvis: Vec<(f64, f64)> = series.pelvis_w_m.iter().map(|(_, p)| (p[0], p[1])).collect();
    let corners: Vec<(f64, f64)> =
        series.footprints.iter().flat_map(|f| f.corners_w_m.iter().map(|c| (c[0], c[1]))).collect();
    let all = || zmp_ref.iter().chain(&zmp_meas).chain(&pelvis).chain(&corners);
    let pad = 0.1;
    // The values' extents, padded; the defaults when there are none or their span is not a
    // finite number above 0 (values so large that the pad is lost in them).
    let extent = |values: Vec<f64>, default: (f64, f64)| {
        range(values.into_iter())
            .map(|(a, b)| (a - pad, b + pad))
            .filter(|(a, b)| (b - a).is_finite() && b > a)
            .unwrap_or(default)
    };
    let (x0, x1) = extent(all().map(|p| p.0).collect(), (-0.2, 0.6));
    let (y0, y1) = extent(all().map(|p| p.1).collect(), (-0.3, 0.3));
    let scale = (1300.0 / (x1 - x0)).min(700.0 / (y1 - y0)).min(2500.0);
    let (left, top) = (80.0, 70.0);
    let (pw, ph) = ((x1 - x0) * scale, (y1 - y0) * scale);
    let legend_x = left + pw + 30.0;
    let width = legend_x + 470.0;
    let height = (top + ph + 60.0).max(top + 330.0);
    let map = Map::new((x0, x1), (left, left + pw), (y0, y1), (top + ph, top));
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r#"<defs><clipPath id="gait-area"><rect x="{left:.1}" y="{top:.1}" width="{pw:.1}" height="{ph:.1}"/></clipPath></defs>"#
    );
    let _ = writeln!(
        s,
        r#"<text x="{left:.1}" y="28" font-size="18">{}</text>"#,
        esc(&format!("LOCH, seen from above: {}", title(series, floor)))
    );
    let _ = writeln!(
        s,
        r##"<text x="{left:.1}" y="50" font-size="13" fill="#555">{}</text>"##,
        esc(&series.trace)
    );
    // The axes: a grid at the ticks, labelled in metres.
    let _ = writeln!(s, r##"<g class="axes" font-size="12" fill="#333">"##);
    if let Some((xs, step)) = ticks(x0, x1, 10) {
        for v in xs {
            let px = map.x(v);
            let _ = writeln!(
                s,
                r##"<line x1="{px:.1}" y1="{top:.1}" x2="{px:.1}" y2="{:.1}" stroke="#e4e4e4"/><text class="tick" data-axis="x" x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
                top + ph,
                top + ph + 16.0,
                tick_label(v, step)
            );
        }
    }
    if let Some((ys, step)) = ticks(y0, y1, 6) {
        for v in ys {
            let py = map.y(v);
            let _ = writeln!(
                s,
                r##"<line x1="{left:.1}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#e4e4e4"/><text class="tick" data-axis="y" x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                left + pw,
                left - 6.0,
                py + 4.0,
                tick_label(v, step)
            );
        }
    }
    let _ = writeln!(
        s,
        r##"<rect x="{left:.1}" y="{top:.1}" width="{pw:.1}" height="{ph:.1}" fill="none" stroke="#888"/>"##
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13">x (m), forward</text>"#,
        left + pw / 2.0,
        top + ph + 38.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13" transform="rotate(-90 {:.1} {:.1})">y (m), left</text>"#,
        left - 52.0,
        top + ph / 2.0,
        left - 52.0,
        top + ph / 2.0
    );
    s.push_str("</g>\n");
    // The floor's features, under everything else.
    let floor_name = floor.map_or("unknown", Floor::name);
    let _ = writeln!(
        s,
        r#"<g data-series="floor" data-floor="{floor_name}" clip-path="url(#gait-area)" fill="{FLOOR_FILL}">"#
    );
    if let Some(floor) = floor {
        draw_floor(&mut s, floor, &map, (x0, x1), (y0, y1));
    }
    s.push_str("</g>\n");
    // The footprints, then the paths.
    let on_picture = |f: &&Footprint| {
        f.centre_w_m.iter().all(|v| v.is_finite())
            && f.corners_w_m.iter().all(|c| drawable(map.x(c[0]), map.y(c[1])))
    };
    let footprints: Vec<&Footprint> = series.footprints.iter().filter(on_picture).collect();
    let _ = writeln!(s, r#"<g data-series="footprints" data-count="{}">"#, footprints.len());
    for f in footprints {
        let (colour, side) = match f.side {
            Side::Left => (LEFT, "left"),
            Side::Right => (RIGHT, "right"),
        };
        let points: Vec<String> =
            f.corners_w_m.iter().map(|c| format!("{:.2},{:.2}", map.x(c[0]), map.y(c[1]))).collect();
        let _ = writeln!(
            s,
            r#"<polygon data-side="{side}" data-centre-m="{:?} {:?}" points="{}" fill="{colour}" fill-opacity="0.12" stroke="{colour}" stroke-width="2"/>"#,
            f.centre_w_m[0],
            f.centre_w_m[1],
            points.join(" ")
        );
    }
    s.push_str("</g>\n");
    let lines = [
        Line {
            name: "pelvis",
            label: if series.pelvis_is_truth {
                "pelvis (ground truth)".into()
            } else {
                "pelvis (estimated: on the planned base foot)".into()
            },
            colour: PELVIS,
            dash: None,
            width: 3.0,
            points: pelvis,
        },
        Line {
            name: "zmp_ref",
            label: "planned ZMP (status zmp_ref)".into(),
            colour: ZMP_REF,
            dash: Some("8 5"),
            width: 2.0,
            points: zmp_ref,
        },
        Line {
            name: "zmp_meas",
            label: "measured ZMP (status zmp_meas)".into(),
            colour: ZMP_MEAS,
            dash: None,
            width: 1.3,
            points: zmp_meas,
        },
    ];
    let _ = writeln!(s, r#"<g clip-path="url(#gait-area)">"#);
    for line in &lines {
        draw_line(&mut s, line, &map);
    }
    s.push_str("</g>\n");
    // The legend.
    let mut y = top + 10.0;
    let _ = writeln!(s, r#"<g class="legend">"#);
    for line in &lines {
        legend_line(&mut s, legend_x, y, line);
        y += 24.0;
    }
    let counts = |side| series.footprints.iter().filter(|f| f.side == side).count();
    legend_box(
        &mut s,
        legend_x,
        y,
        "none",
        LEFT,
        &format!("landed footprints, left ({})", counts(Side::Left)),
    );
    y += 24.0;
    legend_box(
        &mut s,
        legend_x,
        y,
        "none",
        RIGHT,
        &format!("landed footprints, right ({})", counts(Side::Right)),
    );
    y += 24.0;
    let floor_text = match floor {
        Some(f) => format!("floor: {}", floor_label(f)),
        None => "floor: not in this trace (plot --floor NAME)".into(),
    };
    legend_box(&mut s, legend_x, y, FLOOR_FILL, "none", &floor_text);
    y += 30.0;
    for note in &series.notes {
        y = wrapped(&mut s, legend_x, y, note, 52);
    }
    s.push_str("</g>\n</svg>\n");
    s
}

/// Writes `text` in lines of at most about `chars` characters from (x, y); returns the y
/// below it.
fn wrapped(s: &mut String, x: f64, mut y: f64, text: &str, chars: usize) -> f64 {
    let mut line = String::new();
    let mut flush = |line: &mut String, y: &mut f64| {
        let _ = writeln!(
            s,
            r##"<text x="{x:.1}" y="{:.1}" font-size="12" fill="#555">{}</text>"##,
            *y,
            esc(line)
        );
        *y += 16.0;
        line.clear();
    };
    for word in text.split_whitespace() {
        if !line.is_empty() && line.len() + word.len() > chars {
            flush(&mut line, &mut y);
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        flush(&mut line, &mut y);
    }
    y + 4.0
}

/// The floor's raised parts as shapes (the caller clips them to the plot).
fn draw_floor(s: &mut String, floor: &Floor, map: &Map, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) {
    let mut rect = |xa: f64, xb: f64, ya: f64, yb: f64, opacity: f64, label: &str| {
        let (l, r) = (map.x(xa.max(x0)), map.x(xb.min(x1)));
        let (t, b) = (map.y(yb.min(y1)), map.y(ya.max(y0)));
        if r > l && b > t {
            let _ = writeln!(
                s,
                r#"<rect x="{l:.2}" y="{t:.2}" width="{:.2}" height="{:.2}" fill-opacity="{opacity}"><title>{}</title></rect>"#,
                r - l,
                b - t,
                esc(label)
            );
        }
    };
    match floor {
        Floor::Flat => {}
        Floor::Hump { x0_m, x1_m, y0_m, y1_m, height_m, .. } => {
            rect(*x0_m, *x1_m, *y0_m, *y1_m, 0.35, &format!("hump, {:.1} cm", height_m * 100.0));
        }
        Floor::Steps { x0_m, run_m, rise_m, count } => {
            for k in 0..*count {
                let from = x0_m + f64::from(k) * run_m;
                let to = if k + 1 == *count { x1 } else { from + run_m };
                let label = format!("step {}: {:.1} cm up", k + 1, f64::from(k + 1) * rise_m * 100.0);
                rect(from, to, y0, y1, 0.15 * f64::from(k + 1), &label);
            }
        }
        Floor::Slope { x0_m, angle_rad } => {
            rect(*x0_m, x1, y0, y1, 0.2, &format!("slope, {:.1}°", angle_rad.to_degrees()));
        }
        Floor::HeightMap { x0_m, y0_m, cell_m, heights_m } => {
            let rows = heights_m.len().saturating_sub(1) as f64;
            let cols = heights_m.first().map_or(0, Vec::len).saturating_sub(1) as f64;
            rect(*x0_m, x0_m + rows * cell_m, *y0_m, y0_m + cols * cell_m, 0.25, "height map");
        }
    }
}

/// "on the hump floor: 6 steps; fell: ..." from what the trace says.
fn title(series: &Series, floor: Option<&Floor>) -> String {
    let floor = floor.map(|f| format!(" on the {} floor", f.name())).unwrap_or_default();
    let fell = series
        .summary
        .as_ref()
        .and_then(|j| j["fall_reason"].as_str())
        .or(series.fall.as_deref())
        .map(|r| format!("; fell: {r}"))
        .unwrap_or_default();
    format!("{} steps in {:.2} s{floor}{fell}", series.steps_done, series.end_s)
}

/// What a panel of the timeline holds.
enum Body<'a> {
    /// Lines, with a zero line when 0 is in range.
    Lines(Vec<Line<'a>>),
    /// Bars where each foot is in contact.
    Contact,
    /// A series the trace does not carry: its `data-missing` key and why.
    Missing(&'a str, &'a str),
}

/// One panel of the timeline.
struct Panel<'a> {
    title: String,
    height: f64,
    body: Body<'a>,
}

/// A panel of two values over time that the trace may not carry: their two lines when
/// `values` is given, "not in this trace" when it is `None`.
fn pair_panel<'a>(
    title: &str,
    key: &'a str,
    values: Option<&[(f64, [f64; 2])]>,
    names: [&'a str; 2],
    labels: [&'a str; 2],
) -> Panel<'a> {
    let body = match values {
        None => Body::Missing(key, "not in this trace: its planner status carries no such values"),
        Some(values) => Body::Lines(
            [0, 1]
                .map(|k| Line {
                    name: names[k],
                    label: labels[k].into(),
                    colour: [PELVIS, ZMP_REF][k],
                    dash: None,
                    width: 1.5,
                    points: values.iter().map(|(t, v)| (*t, v[k])).collect(),
                })
                .into(),
        ),
    };
    Panel { title: title.to_string(), height: if values.is_some() { 130.0 } else { 50.0 }, body }
}

/// A line of the timeline.
fn line<'a>(
    name: &'a str,
    label: &str,
    colour: &'a str,
    dash: Option<&'a str>,
    width: f64,
    points: Vec<(f64, f64)>,
) -> Line<'a> {
    Line { name, label: label.to_string(), colour, dash, width, points }
}

/// The time plots: stacked panels over one time axis in seconds, the walking phases shaded
/// behind each: the ZMP (desired and measured, x and y), the margin, the pelvis height, each
/// sole's height and contact, the balance offset and the landing corrections.
#[must_use]
pub fn timeline_svg(series: &Series, floor: Option<&Floor>) -> String {
    let timed = |v: &Timed<[f64; 2]>, k: usize| v.iter().map(|(t, p)| (*t, p[k])).collect::<Vec<_>>();
    let mut margin =
        vec![line("margin", "measured ZMP (status)", ZMP_MEAS, None, 1.5, series.margin_m.clone())];
    if !series.truth_margin_m.is_empty() {
        margin.push(line(
            "margin_truth",
            "true ZMP (ground truth)",
            PELVIS,
            Some("6 4"),
            1.5,
            series.truth_margin_m.clone(),
        ));
    }
    let estimate = if series.pelvis_is_truth { "" } else { " (estimated)" };
    let panels = [
        Panel {
            title: "ZMP x in {W} (m)".into(),
            height: 150.0,
            body: Body::Lines(vec![
                line("zmp_ref_x", "desired", ZMP_REF, Some("8 5"), 2.0, timed(&series.zmp_ref_w_m, 0)),
                line("zmp_meas_x", "measured", ZMP_MEAS, None, 1.3, timed(&series.zmp_meas_w_m, 0)),
            ]),
        },
        Panel {
            title: "ZMP y in {W} (m)".into(),
            height: 150.0,
            body: Body::Lines(vec![
                line("zmp_ref_y", "desired", ZMP_REF, Some("8 5"), 2.0, timed(&series.zmp_ref_w_m, 1)),
                line("zmp_meas_y", "measured", ZMP_MEAS, None, 1.3, timed(&series.zmp_meas_w_m, 1)),
            ]),
        },
        Panel {
            title: "ZMP margin to the support polygon's edge (m)".into(),
            height: 130.0,
            body: Body::Lines(margin),
        },
        Panel {
            title: "pelvis height in {W} (m)".into(),
            height: 110.0,
            body: Body::Lines(vec![line(
                "pelvis_z",
                &format!("pelvis z{estimate}"),
                PELVIS,
                None,
                1.8,
                series.pelvis_w_m.iter().map(|(t, p)| (*t, p[2])).collect(),
            )]),
        },
        Panel {
            title: "sole height in {W} (m)".into(),
            height: 130.0,
            body: Body::Lines(vec![
                line(
                    "sole_z_left",
                    &format!("left sole{estimate}"),
                    LEFT,
                    None,
                    1.8,
                    timed(&series.sole_z_m, 0),
                ),
                line(
                    "sole_z_right",
                    &format!("right sole{estimate}"),
                    RIGHT,
                    None,
                    1.8,
                    timed(&series.sole_z_m, 1),
                ),
            ]),
        },
        Panel {
            title: if series.contact_rule.is_empty() {
                "sole contact".into()
            } else {
                format!("sole contact ({})", series.contact_rule)
            },
            height: 56.0,
            body: Body::Contact,
        },
        pair_panel(
            "balance controller: pelvis offset (m)",
            "balance_offset",
            series.balance_offset_m.as_deref(),
            ["balance_offset_x", "balance_offset_y"],
            ["x", "y"],
        ),
        pair_panel(
            "landing controller: ankle corrections (rad)",
            "landing",
            series.landing_rad.as_deref(),
            ["landing_roll", "landing_pitch"],
            ["Δγ (roll)", "Δβ (pitch)"],
        ),
    ];
    let (left, right_gap, width) = (90.0, 270.0, 1400.0);
    let pw = width - left - right_gap;
    let legend_x = left + pw + 20.0;
    let end = if series.end_s > 0.0 { series.end_s } else { 1.0 };
    let gap = 54.0;
    let top = 104.0;
    let height = top + panels.iter().map(|p| p.height + gap).sum::<f64>() + 10.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
    let _ = writeln!(
        s,
        r#"<text x="{left:.1}" y="26" font-size="18">{}</text>"#,
        esc(&format!("LOCH over time: {}", title(series, floor)))
    );
    let notes =
        if series.notes.is_empty() { String::new() } else { format!(" — {}", series.notes.join("; ")) };
    let _ = writeln!(
        s,
        r##"<text x="{left:.1}" y="46" font-size="12" fill="#555">{}</text>"##,
        esc(&format!("{}{notes}", series.trace))
    );
    // The phases' legend: the stages the trace went through.
    let _ = writeln!(s, r#"<g class="legend" data-legend="phases">"#);
    let mut x = left;
    for stage in Stage::ALL.into_iter().filter(|st| series.phases.iter().any(|p| p.stage == *st)) {
        legend_box(&mut s, x, 72.0, stage.colour(), "#999", stage.label());
        x += 50.0 + 7.0 * stage.label().chars().count() as f64;
    }
    s.push_str("</g>\n");
    // The phases' shading, drawn once from y 0 to 1 and used behind each panel, scaled to it.
    let shading =
        phase_shading(&series.phases, &Map::new((0.0, end), (left, left + pw), (0.0, 1.0), (1.0, 0.0)), end);
    let _ = writeln!(
        s,
        r#"<defs><g id="phase-shading" class="phases" data-series="phases" data-count="{}">"#,
        shading.len()
    );
    for &(stage, a, b) in &shading {
        let _ = writeln!(
            s,
            r#"<rect data-phase="{}" x="{a:.2}" y="0" width="{:.2}" height="1" fill="{}"/>"#,
            stage.key(),
            b - a,
            stage.colour()
        );
    }
    s.push_str("</g></defs>\n");
    let mut y = top;
    for (k, panel) in panels.iter().enumerate() {
        let (pt, pb) = (y, y + panel.height);
        let _ = writeln!(
            s,
            r#"<text x="{left:.1}" y="{:.1}" font-size="14" font-weight="bold">{}</text>"#,
            pt - 8.0,
            esc(&panel.title)
        );
        let tmap = Map::new((0.0, end), (left, left + pw), (0.0, 1.0), (pb, pt));
        // The phases behind.
        let _ = writeln!(
            s,
            r##"<use href="#phase-shading" transform="translate(0 {pt:.1}) scale(1 {:.1})"/>"##,
            panel.height
        );
        // The time axis.
        if let Some((ts, step)) = ticks(0.0, end, 14) {
            for t in ts {
                let px = tmap.x(t);
                let _ = writeln!(
                    s,
                    r##"<line x1="{px:.1}" y1="{pt:.1}" x2="{px:.1}" y2="{pb:.1}" stroke="#ffffff" stroke-opacity="0.8"/><text class="tick" data-axis="t" x="{px:.1}" y="{:.1}" text-anchor="middle" font-size="11">{}</text>"##,
                    pb + 14.0,
                    tick_label(t, step)
                );
            }
        }
        if k + 1 == panels.len() {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13">t (s)</text>"#,
                left + pw / 2.0,
                pb + 32.0
            );
        }
        match &panel.body {
            Body::Lines(lines) => {
                lines_panel(&mut s, lines, (0.0, end), (left, left + pw), (pt, pb), legend_x)
            }
            Body::Contact => contact_panel(&mut s, series, &tmap, pt, (left, legend_x)),
            Body::Missing(key, why) => {
                let _ = writeln!(
                    s,
                    r##"<text data-missing="{key}" x="{:.1}" y="{:.1}" text-anchor="middle" font-size="14" fill="#666">{}</text>"##,
                    left + pw / 2.0,
                    (pt + pb) / 2.0 + 5.0,
                    esc(why)
                );
            }
        }
        let _ = writeln!(
            s,
            r##"<rect x="{left:.1}" y="{pt:.1}" width="{pw:.1}" height="{:.1}" fill="none" stroke="#888"/>"##,
            panel.height
        );
        y = pb + gap;
    }
    s.push_str("</svg>\n");
    s
}

/// The phases' shading over `0..end_s`, each (stage, from px, to px) on `tmap`: a span a pixel
/// wide or more as it is; of the narrower ones, per pixel, the stage that covers most of it,
/// so that a long trace's shading is no larger than the picture; touching rectangles of one
/// stage as one.
fn phase_shading(phases: &[PhaseSpan], tmap: &Map, end_s: f64) -> Vec<(Stage, f64, f64)> {
    #[derive(Default)]
    struct Shading {
        out: Vec<(Stage, f64, f64)>,
        /// The pixel under way: its first px, and how much of it each stage covers (px).
        pixel: Option<(f64, [f64; Stage::ALL.len()])>,
    }
    impl Shading {
        fn add(&mut self, stage: Stage, a: f64, b: f64) {
            let a = self.out.last().map_or(a, |last| last.2.max(a));
            match self.out.last_mut() {
                _ if b <= a => {}
                Some(last) if last.0 == stage && a - last.2 < 1e-9 => last.2 = b,
                _ => self.out.push((stage, a, b)),
            }
        }
        fn flush(&mut self) {
            if let Some((px, cover)) = self.pixel.take() {
                let most = (0..cover.len()).max_by(|&i, &j| cover[i].total_cmp(&cover[j])).unwrap_or(0);
                self.add(Stage::ALL[most], px, px + 1.0);
            }
        }
    }
    let mut shading = Shading::default();
    for span in phases {
        let (a, b) = (tmap.x(span.t0_s.max(0.0)), tmap.x(span.t1_s.min(end_s)));
        if !(b > a && a.is_finite() && b.is_finite()) {
            continue;
        }
        if b - a >= 1.0 {
            shading.flush();
            shading.add(span.stage, a, b);
            continue;
        }
        let px = a.floor();
        if shading.pixel.is_some_and(|(p, _)| p != px) {
            shading.flush();
        }
        shading.pixel.get_or_insert((px, [0.0; Stage::ALL.len()])).1[span.stage.index()] += b - a;
    }
    shading.flush();
    shading.out
}

/// The lines of a panel over `t0..t1`, its y axis fitted to their values.
fn lines_panel(
    s: &mut String,
    lines: &[Line],
    (t0, t1): (f64, f64),
    (left, right): (f64, f64),
    (pt, pb): (f64, f64),
    legend_x: f64,
) {
    // The values' range, padded; ±1 when its span is not a finite number above 0.
    let (lo, hi) = range(lines.iter().flat_map(|l| l.points.iter().map(|p| p.1)))
        .map(|(lo, hi)| {
            let pad = ((hi - lo) * 0.08).max(1e-3);
            (lo - pad, hi + pad)
        })
        .filter(|(lo, hi)| (hi - lo).is_finite() && hi > lo)
        .unwrap_or((-1.0, 1.0));
    let map = Map::new((t0, t1), (left, right), (lo, hi), (pb, pt));
    if let Some((ys, step)) = ticks(lo, hi, 5) {
        for v in ys {
            let py = map.y(v);
            let stroke =
                if v == 0.0 { r##"stroke="#777""## } else { r##"stroke="#ffffff" stroke-opacity="0.8""## };
            let _ = writeln!(
                s,
                r#"<line x1="{left:.1}" y1="{py:.1}" x2="{right:.1}" y2="{py:.1}" {stroke}/><text class="tick" data-axis="y" x="{:.1}" y="{:.1}" text-anchor="end" font-size="11">{}</text>"#,
                left - 6.0,
                py + 4.0,
                tick_label(v, step)
            );
        }
    }
    for line in lines {
        draw_line(s, line, &map);
    }
    for (k, line) in lines.iter().enumerate() {
        legend_line(s, legend_x, pt + 12.0 + 22.0 * k as f64, line);
    }
}

/// A bar per foot where its sole is in contact.
fn contact_panel(s: &mut String, series: &Series, tmap: &Map, pt: f64, (left, legend_x): (f64, f64)) {
    for (k, (name, label, colour)) in
        [("contact_left", "left", LEFT), ("contact_right", "right", RIGHT)].into_iter().enumerate()
    {
        let y = pt + 6.0 + 24.0 * k as f64;
        // Spans less than a pixel apart as one, so a long trace's bars are no more than the
        // picture has room for.
        let mut spans: Vec<(f64, f64)> = Vec::new();
        for &(a, b) in &series.contact[k] {
            match spans.last_mut() {
                Some(last) if tmap.x(a) - tmap.x(last.1) < 1.0 => last.1 = last.1.max(b),
                _ => spans.push((a, b)),
            }
        }
        let _ = writeln!(s, r#"<g data-series="{name}" data-count="{}" fill="{colour}">"#, spans.len());
        for (a, b) in spans {
            let (xa, xb) = (tmap.x(a), tmap.x(b));
            let _ = writeln!(
                s,
                r#"<rect x="{xa:.2}" y="{y:.1}" width="{:.2}" height="18" data-t-s="{a:?} {b:?}"/>"#,
                (xb - xa).max(0.5)
            );
        }
        s.push_str("</g>\n");
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end" font-size="12">{label}</text>"#,
            left - 6.0,
            y + 13.0
        );
        legend_box(s, legend_x, y + 9.0, colour, "none", &format!("{label} sole in contact"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        let (t, step) = ticks(0.0, 1.0, 5).unwrap();
        assert_eq!(step, 0.2);
        assert_eq!(t.len(), 6);
        assert_eq!((t[0], t[5]), (0.0, 1.0));
        let (t, step) = ticks(-0.037, 0.112, 4).unwrap();
        assert_eq!(step, 0.05);
        assert_eq!(t, vec![0.0, 0.05, 0.1]);
        let labels: Vec<String> = t.iter().map(|v| tick_label(*v, step)).collect();
        assert_eq!(labels, ["0.00", "0.05", "0.10"]);
        let (t, step) = ticks(0.0, 12.3, 14).unwrap();
        assert_eq!(step, 1.0);
        assert_eq!(t.last(), Some(&12.0));
        assert_eq!(tick_label(3.0, step), "3");
        assert_eq!(tick_label(-1e-17, 0.1), "0.0", "never -0");
        assert_eq!(tick_label(-0.25, 0.05), "-0.25");
        assert!(ticks(1.0, 1.0, 5).is_none() && ticks(0.0, f64::NAN, 5).is_none());
    }

    #[test]
    fn ticks_refuse_a_span_that_is_not_finite() {
        // A span beyond f64 (the i32 exponent once overflowed here), one too small to have a
        // step, and infinite ends: no ticks, no panic.
        for (lo, hi) in [
            (-f64::MAX, f64::MAX),
            (-1e308, 1e308),
            (0.0, 5e-324),
            (0.0, f64::INFINITY),
            (f64::NEG_INFINITY, 0.0),
        ] {
            assert!(ticks(lo, hi, 5).is_none(), "{lo} {hi}");
        }
        // Huge but finite: finite ticks.
        for (lo, hi) in [(0.0, f64::MAX), (-f64::MAX / 2.0, f64::MAX / 2.0), (1e300, 1e300 + 1e286)] {
            let (t, step) = ticks(lo, hi, 14).unwrap_or_else(|| panic!("{lo} {hi}"));
            assert!(step.is_finite() && !t.is_empty() && t.len() <= 30, "{lo} {hi}: {t:?}");
            assert!(t.iter().all(|v| v.is_finite() && *v >= lo && *v <= hi), "{lo} {hi}: {t:?}");
        }
    }

    #[test]
    fn unknown_values_are_gaps_not_zeros() {
        let pts = [(0.0, 0.0), (10.0, 1.0), (f64::NAN, 5.0), (f64::NAN, f64::NAN), (20.0, 2.0), (30.0, 3.0)];
        let (d, n) = path_d(&thin(&pts, 0.5));
        assert_eq!(n, 4);
        assert_eq!(d, "M0.00,0.00 L10.00,1.00 M20.00,2.00 L30.00,3.00");
        assert!(!d.contains("NaN"));
        // Only NaN: nothing drawn at all (not a line at zero).
        assert_eq!(path_d(&thin(&[(f64::NAN, 1.0), (2.0, f64::NAN)], 0.5)), (String::new(), 0));
        // Close points merge, keeping the last of a run; a jump is kept.
        let dense: Vec<(f64, f64)> =
            (0..100).map(|k| (f64::from(k) * 0.1, 0.0)).chain([(10.0, 50.0)]).collect();
        let thinned = thin(&dense, 0.5);
        assert!(thinned.len() < 30, "{}", thinned.len());
        assert_eq!(thinned.first(), Some(&(0.0, 0.0)));
        assert_eq!(thinned.last(), Some(&(10.0, 50.0)));
        for p in &dense {
            let near = thinned.iter().any(|k| (k.0 - p.0).hypot(k.1 - p.1) <= 0.5);
            assert!(near, "{p:?} is within half a pixel of a point kept: {thinned:?}");
        }
    }

    #[test]
    fn a_long_series_keeps_each_columns_extremes_and_its_gaps() {
        // Ten minutes at 1 kHz, a wobble, with a gap of a tenth of a second in the middle.
        let span_s = 600.0;
        let n = 600_000;
        let value = |k: usize| {
            let t = k as f64 * 1e-3;
            [(t * 7.0).sin() + 1e-3 * (k % 17) as f64, -(t * 0.5).cos()]
        };
        let gap = |k: usize| (300_000..300_100).contains(&k);
        let mut d = Decimated::<2>::new(span_s);
        for k in 0..n {
            let t = k as f64 * 1e-3;
            d.push(t, if gap(k) { [f64::NAN, 1.0] } else { value(k) });
        }
        let kept = d.finish();
        assert!(kept.len() <= (2 * 2 + 1) * COLUMNS, "{} samples kept of {n}", kept.len());
        assert!(kept.len() >= 2 * COLUMNS, "the extremes of every column: {}", kept.len());
        assert!(kept.windows(2).all(|w| w[0].0 < w[1].0), "in time order, once each");
        // Every sample kept is one that came, or a gap.
        for (t, v) in &kept {
            let k = (t * 1e3).round() as usize;
            assert!(v.iter().all(|x| x.is_nan()) || *v == value(k), "{t} {v:?}");
        }
        let gaps: Vec<f64> = kept.iter().filter(|(_, v)| v[0].is_nan()).map(|(t, _)| *t).collect();
        assert_eq!(gaps.len(), 1, "one gap, kept once: {gaps:?}");
        assert!((gaps[0] - 300.0).abs() < 1e-9);
        // In each column the smallest and the largest value are kept exactly.
        let column_s = span_s / COLUMNS as f64;
        for c in [0, 1, 999, 1500, COLUMNS - 1] {
            let in_column = |t: f64| (t / column_s).floor() as usize == c;
            let all: Vec<[f64; 2]> =
                (0..n).filter(|&k| !gap(k) && in_column(k as f64 * 1e-3)).map(value).collect();
            let ours: Vec<[f64; 2]> =
                kept.iter().filter(|(t, v)| in_column(*t) && v[0].is_finite()).map(|(_, v)| *v).collect();
            for i in 0..2 {
                let extremes = |v: &[[f64; 2]]| range(v.iter().map(|x| x[i]));
                assert_eq!(extremes(&ours), extremes(&all), "column {c}, value {i}");
            }
        }
        // A short series is kept whole.
        let mut d = Decimated::<1>::new(10.0);
        for k in 0..100 {
            d.push(f64::from(k) * 0.1, [f64::from(k)]);
        }
        assert_eq!(d.finish().len(), 100);
    }

    #[test]
    fn contact_is_the_landing_controllers_firm_contact() {
        let rule = ContactDetector::new(20.0, 3, 200.0, 1);
        assert!(rule.firm(&[30.0, 30.0, 25.0, 0.0]) && !rule.firm(&[300.0, 300.0, 0.0, 0.0]));
        assert!(rule.firm(&[150.0, 0.0, 0.0, 60.0]), "two opposite corners carrying the load");
        assert!(!rule.firm(&[f64::NAN; 4]), "unknown is not contact");
        assert_eq!(
            contact_rule(&rule),
            "firm: 3 of 4 sensors at 20 N or more, or two opposite at 20 N or more carrying 200 N together"
        );
        assert_eq!(
            contact_rule(&ContactDetector::new(15.0, 2, 0.0, 1)),
            "firm: 2 of 4 sensors at 15 N or more"
        );
        let spans = |samples: &[(f64, bool)], merge_s: f64, (from, to): (f64, f64)| {
            let mut c = ContactSpans::new(merge_s);
            for &(t, on) in samples {
                c.set(t, on);
            }
            c.finish(from, to)
        };
        let samples = [(0.0, true), (0.1, true), (0.2, false), (0.3, false), (0.4, true), (0.5, true)];
        assert_eq!(spans(&samples, 0.01, (0.0, 0.6)), vec![(0.0, 0.2), (0.4, 0.6)]);
        assert_eq!(spans(&samples, 0.25, (0.0, 0.6)), vec![(0.0, 0.6)], "a flicker shorter than a column");
        let clipped = spans(&samples, 0.01, (0.1, 0.45));
        assert!(
            clipped.len() == 2 && (clipped[1].1 - 0.35).abs() < 1e-12,
            "from the first status: {clipped:?}"
        );
        assert!(spans(&[], 0.01, (0.0, 1.0)).is_empty());
    }

    #[test]
    fn a_walk_is_anything_but_standing() {
        assert!(!walking(PlannerState::Standing, 0, 0, 0));
        assert!(walking(PlannerState::Walking, 0, 0, 0), "the start phase");
        assert!(!walking(PlannerState::Standing, 0, 2, 2), "standing after an earlier walk");
        assert!(walking(PlannerState::Standing, 0, 3, 2), "a step done in the trace");
        assert!(walking(PlannerState::Walking, 2, 0, 0));
        assert_eq!(Stage::of(PlannerState::Walking, 2), Stage::Two);
        assert_eq!(Stage::of(PlannerState::Stopping, 0), Stage::StartStop);
        assert_eq!(Stage::of(PlannerState::Fault, 3), Stage::Fault);
        assert!(Stage::of(PlannerState::Walking, 3).double_support());
        assert!(!Stage::Four.double_support());
    }

    #[test]
    fn without_ground_truth_the_robot_stands_on_the_planned_base_foot() {
        let viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let sole = viz.soles()[0];
        let straight = [0.0; JOINT_COUNT];
        // The plan has the left foot's ankle at (0.4, 0.09, 0.1), turned 0.2 rad.
        let w_from_pv =
            viz.pelvis_on_foot(loch_msg::Side::Left, [0.4, 0.09, 0.1], [0.0, 0.0, 0.2], &straight);
        let mut placed = Placed::new(1.0);
        let pelvis = w_from_pv.map(|p| p.translation.vector.into()).unwrap();
        placed.sample(0.0, &viz, pelvis, w_from_pv, Some(&straight), [true, true], true);
        placed.sample(0.5, &viz, [f64::NAN; 3], None, None, [true, true], true);
        placed.landed();
        let (pelvis, z) = (placed.pelvis_w_m.finish(), placed.sole_z_m.finish());
        let [x, y, h] = pelvis[0].1;
        assert!((0.3..0.5).contains(&x) && (-0.1..0.1).contains(&y), "over the base foot: {pelvis:?}");
        assert!(h - 0.1 > 0.6, "a straight leg above the ankle: {h}");
        // The base sole an ankle height below the planned ankle, the other (straight legs,
        // level pelvis) beside it at the same height.
        let floor = 0.1 - sole.ankle_height_m();
        assert!((z[0].1[0] - floor).abs() < 1e-9 && (z[0].1[1] - floor).abs() < 1e-9, "{z:?}");
        assert!(pelvis[1].1.iter().chain(&z[1].1).all(|v| v.is_nan()), "unknown joints: unknown, not 0");
        // The footprints: both soles, the feet a hip spacing apart, turned with the base foot.
        let feet = placed.footprints;
        assert_eq!(feet.iter().map(|f| f.side).collect::<Vec<_>>(), [Side::Left, Side::Right]);
        let between = (feet[0].centre_w_m[0] - feet[1].centre_w_m[0])
            .hypot(feet[0].centre_w_m[1] - feet[1].centre_w_m[1]);
        assert!((0.1..0.3).contains(&between), "{feet:?}");
        let c = feet[0].corners_w_m;
        let (along, across) =
            ([c[0][0] - c[3][0], c[0][1] - c[3][1]], [c[0][0] - c[1][0], c[0][1] - c[1][1]]);
        assert!((along[0].hypot(along[1]) - sole.length_m).abs() < 1e-9);
        assert!((across[0].hypot(across[1]) - sole.width_m).abs() < 1e-9);
        assert!((along[1].atan2(along[0]) - 0.2).abs() < 1e-9, "the sole turned as the plan has the foot");
        // The same foot in the same place (give or take a few millimetres) once.
        let mut all = Vec::new();
        let at = |f: &Footprint| f.centre_w_m;
        add_footprint(&mut all, feet[0], at);
        let shifted =
            |d: f64| Footprint { centre_w_m: [feet[0].centre_w_m[0] + d, feet[0].centre_w_m[1]], ..feet[0] };
        add_footprint(&mut all, shifted(0.005), at);
        add_footprint(&mut all, feet[1], at);
        add_footprint(&mut all, shifted(0.15), at);
        add_footprint(&mut all, Footprint { centre_w_m: [f64::NAN, 0.0], ..feet[0] }, at);
        assert_eq!(all.len(), 3, "{all:?}");
    }

    #[test]
    fn text_is_escaped_and_forbidden_characters_replaced() {
        assert_eq!(esc(r#"a & <b> "c""#), "a &amp; &lt;b&gt; &quot;c&quot;");
        assert_eq!(esc("tab\tline\ncr\r"), "tab\tline\ncr\r", "allowed in XML");
        assert_eq!(
            esc("nul\u{0} bell\u{7} esc\u{1b} \u{fffe}\u{ffff}"),
            "nul\u{fffd} bell\u{fffd} esc\u{fffd} \u{fffd}\u{fffd}"
        );
        assert_eq!(esc("é ✓ 𝄞"), "é ✓ 𝄞");
    }

    /// The attribute values of an SVG.
    fn attributes(svg: &str) -> Vec<&str> {
        svg.split("=\"").skip(1).filter_map(|rest| rest.split('"').next()).collect()
    }

    #[test]
    fn huge_and_unknown_values_never_reach_the_pictures_attributes() {
        let huge = [f64::MAX, -f64::MAX, 1e308, -1e308, f64::INFINITY, f64::NAN, 1e300];
        let mut s = walked();
        for (k, v) in huge.into_iter().enumerate() {
            let t = 0.1 * k as f64;
            s.zmp_ref_w_m.push((t, [v, -v]));
            s.zmp_meas_w_m.push((t, [v, 0.0]));
            s.margin_m.push((t, v));
            s.pelvis_w_m.push((t, [v, v, v]));
            s.sole_z_m.push((t, [v, -v]));
        }
        s.footprints.push(Footprint {
            side: Side::Left,
            corners_w_m: [[1e308, -1e308]; 4],
            centre_w_m: [1e308, 0.0],
        });
        s.balance_offset_m = Some(vec![(0.0, [f64::MAX, -f64::MAX]), (1.0, [0.0, 0.0])]);
        s.landing_rad = Some(vec![(0.0, [1e300, f64::NAN])]);
        for svg in [gait_svg(&s, Some(&Floor::paper_hump(0.15, 0.18))), timeline_svg(&s, None)] {
            let bad: Vec<&str> = attributes(&svg)
                .into_iter()
                .filter(|a| a.contains("NaN") || a.contains("inf") || a.len() > 100_000)
                .collect();
            assert!(bad.is_empty(), "{bad:?}");
            assert!(
                attributes(&svg).iter().all(|a| a.split([' ', ',', 'M', 'L']).all(|n| n.len() < 40)),
                "no 300-digit numbers"
            );
        }
        // Only huge values: the default extents.
        let only = Series { zmp_ref_w_m: vec![(0.0, [-f64::MAX, 0.0]), (1.0, [f64::MAX, 0.0])], ..walked() };
        let gait = gait_svg(&only, None);
        assert!(attributes(&gait).iter().all(|a| !a.contains("NaN") && !a.contains("inf")));
        assert!(gait.contains(r#"data-axis="x""#), "axes over the default extents");
    }

    #[test]
    fn a_long_walks_shading_is_no_larger_than_the_picture() {
        // Ten minutes of 0.2 s phases: 3000 spans, far less than a pixel each.
        let phases: Vec<PhaseSpan> = (0..3000)
            .map(|k| PhaseSpan {
                stage: Stage::ALL[2 + k % 4],
                t0_s: 0.2 * k as f64,
                t1_s: 0.2 * (k + 1) as f64,
            })
            .collect();
        let map = Map::new((0.0, 600.0), (0.0, 1000.0), (0.0, 1.0), (1.0, 0.0));
        let shading = phase_shading(&phases, &map, 600.0);
        assert!(shading.len() <= 1000, "{}", shading.len());
        assert!(
            shading.windows(2).all(|w| w[0].2 <= w[1].1 + 1e-9 && w[0].1 < w[0].2),
            "in order, not overlapping"
        );
        assert!(
            (shading[0].1, shading.last().map(|s| s.2)) == (0.0, Some(1000.0)),
            "{:?}",
            (shading.first(), shading.last())
        );
        // Wide spans as they are.
        let wide =
            phase_shading(&phases[..10], &Map::new((0.0, 2.0), (0.0, 1000.0), (0.0, 1.0), (1.0, 0.0)), 2.0);
        assert_eq!(wide.len(), 10);
        assert!(wide.iter().zip(&phases).all(|(w, p)| w.0 == p.stage && (w.1 - p.t0_s * 500.0).abs() < 1e-9));
    }

    /// A status of a synthetic trace.
    fn status(k: u64, state: PlannerState, phase: u8, steps_done: u32, outputs: Option<f64>) -> StatusRecord {
        let out = outputs.unwrap_or(f64::NAN);
        StatusRecord {
            seq: k,
            t_ns: k * 5_000_000,
            state,
            phase,
            base_foot: loch_msg::Side::Right,
            zmp_ref_w_m: [0.001 * k as f64, 0.0],
            zmp_meas_w_m: [0.001 * k as f64, 0.01],
            com_w_m: [0.0, 0.0, 0.8],
            zmp_margin_m: 0.04,
            steps_done,
            last_fault: None,
            base_foot_w_m: [0.0, -0.09, 0.07],
            base_foot_w_rpy_rad: [0.0; 3],
            other_foot_w_m: [0.0, 0.09, 0.07],
            target_foot_w_m: [0.3, 0.09, 0.07],
            target_foot_w_rpy_rad: [0.0; 3],
            balance_offset_m: [out, -out],
            landing_rad: [out * 0.1, out],
        }
    }

    /// A trace of `statuses` in `dir` (its configuration `toml`, if any), cut to `keep` of its
    /// bytes.
    fn trace(dir: &Path, statuses: &[StatusRecord], toml: Option<&str>, keep: Option<f64>) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let path = dir.join("trace.mcap");
        let options =
            loch_trace::TraceOptions { overwrite: true, chunk_interval_ns: 50_000_000, ..Default::default() };
        let mut w = loch_trace::TraceWriter::create(&path, options).unwrap();
        w.attach("loch.urdf", "application/xml", loch_model::NOMINAL_URDF.as_bytes()).unwrap();
        if let Some(toml) = toml {
            w.attach("loch.toml", "application/toml", toml.as_bytes()).unwrap();
        }
        for st in statuses {
            w.write(loch_trace::Topic::Status, st.t_ns, st.t_ns, st).unwrap();
        }
        w.finish().unwrap();
        if let Some(keep) = keep {
            let bytes = std::fs::read(&path).unwrap();
            std::fs::write(&path, &bytes[..(bytes.len() as f64 * keep) as usize]).unwrap();
        }
        path
    }

    fn temp_dir(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("loch-plots-{name}-{}", std::process::id()))
    }

    #[test]
    fn a_planner_that_stood_throughout_is_no_walk_and_leaves_no_older_picture() {
        let dir = temp_dir("stood");
        let config = loch_config::DEFAULT_TOML;
        // Standing after an earlier walk: two steps done, and done throughout.
        let stood: Vec<StatusRecord> =
            (0..100).map(|k| status(k, PlannerState::Standing, 0, 2, Some(0.0))).collect();
        let path = trace(&dir, &stood, Some(config), None);
        for file in [GAIT_SVG, TIMELINE_SVG] {
            std::fs::write(dir.join(file), "<svg>an older walk</svg>").unwrap();
        }
        let e = write_pictures(&path, &dir, None).unwrap_err();
        let no_walk = e.downcast_ref::<NoWalk>().unwrap_or_else(|| panic!("{e:#}"));
        assert!(no_walk.why.contains("stood throughout its 100 status messages"), "{e}");
        assert!(e.to_string().contains("nothing to plot"), "{e}");
        assert!(
            !dir.join(GAIT_SVG).exists() && !dir.join(TIMELINE_SVG).exists(),
            "the older pictures are gone"
        );
        // With its configuration unreadable and its end cut off, the message says so too.
        let cut = trace(&dir, &stood, Some("[landing]\ncontact_sensors = \"three\"\n"), Some(0.6));
        let e = read(&cut).unwrap_err().to_string();
        assert!(
            e.contains("no walk in")
                && e.contains("loch.toml does not parse")
                && e.contains("contact_sensors"),
            "{e}"
        );
        assert!(e.contains("the trace is truncated"), "{e}");
        // A step done within the trace is a walk, even standing: pictures again, with the
        // controllers' outputs, and the contact rule of the trace's configuration.
        let mut stepped = stood.clone();
        for st in &mut stepped[50..] {
            st.steps_done = 3;
        }
        let sensors3 = config.replace("contact_sensors = 3", "contact_sensors = 4");
        assert_ne!(sensors3, config, "the default configuration names contact_sensors");
        let path = trace(&dir, &stepped, Some(&sensors3), None);
        let [gait, timeline] = write_pictures(&path, &dir, None).unwrap();
        assert!(std::fs::read_to_string(gait).unwrap().starts_with("<svg"));
        let timeline = std::fs::read_to_string(timeline).unwrap();
        assert!(timeline.contains("firm: 4 of 4 sensors"), "the trace's rule");
        assert!(
            timeline.contains(r#"data-series="balance_offset_x" data-points="#),
            "the controllers' outputs"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_ten_minute_trace_is_read_into_series_and_pictures_no_larger_than_a_short_ones() {
        let dir = temp_dir("long");
        let size = |minutes: u64| {
            // A status every 5 ms, the phases cycling every 0.4 s.
            let statuses: Vec<StatusRecord> = (0..minutes * 12_000)
                .map(|k| {
                    let mut st = status(k, PlannerState::Walking, (k / 80 % 4) as u8 + 1, 0, Some(1e-6));
                    st.zmp_ref_w_m = [(k as f64 * 0.01).sin(), (k as f64 * 0.003).cos()];
                    st
                })
                .collect();
            let s = read(&trace(&dir, &statuses, Some(loch_config::DEFAULT_TOML), None)).unwrap();
            assert_eq!(s.statuses, statuses.len());
            let lengths = [s.zmp_ref_w_m.len(), s.zmp_meas_w_m.len(), s.margin_m.len()];
            assert!(lengths.iter().all(|&n| n <= 5 * COLUMNS), "{minutes} min: {lengths:?}");
            (gait_svg(&s, None).len(), timeline_svg(&s, None).len())
        };
        let (short, long) = (size(10), size(30));
        assert!(
            long.0 < short.0 * 5 / 4 && long.1 < short.1 * 5 / 4 && long.1 < 600_000,
            "10 min: {short:?} B, 30 min: {long:?} B"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_controllers_outputs_come_from_the_status_and_older_traces_lack_them() {
        let dir = temp_dir("outputs");
        let walk = |outputs: Option<f64>| -> Vec<StatusRecord> {
            (0..200)
                .map(|k| {
                    status(k, PlannerState::Walking, (k / 50) as u8 + 1, 0, outputs.map(|o| o * k as f64))
                })
                .collect()
        };
        let s = read(&trace(&dir, &walk(Some(1e-4)), Some(loch_config::DEFAULT_TOML), None)).unwrap();
        let offset = s.balance_offset_m.expect("the balance offset");
        let landing = s.landing_rad.expect("the landing corrections");
        assert_eq!(offset.len(), 200);
        assert!((offset[199].1[0] - 0.0199).abs() < 1e-12 && (offset[199].1[1] + 0.0199).abs() < 1e-12);
        assert!((landing[100].1[0] - 0.001).abs() < 1e-12);
        assert_eq!(
            s.phases.iter().map(|p| p.stage).collect::<Vec<_>>(),
            [Stage::One, Stage::Two, Stage::Three, Stage::Four]
        );
        assert!(s.notes.iter().all(|n| !n.contains("loch.toml")), "{:?}", s.notes);
        assert!(s.notes.iter().any(|n| n.contains("no ground truth")), "{:?}", s.notes);
        // An older trace: NaN throughout, "not in this trace"; no configuration: the defaults.
        let s = read(&trace(&dir, &walk(None), None, None)).unwrap();
        assert!(s.balance_offset_m.is_none() && s.landing_rad.is_none());
        assert!(
            s.notes.iter().any(|n| n.contains("no loch.toml") && n.contains("built-in")),
            "{:?}",
            s.notes
        );
        assert_eq!(
            s.contact_rule,
            contact_rule(&ContactDetector::new(20.0, 3, 200.0, 1)),
            "LandingConfig::default()"
        );
        let timeline = timeline_svg(&s, None);
        assert!(
            timeline.contains(r#"data-missing="balance_offset""#)
                && timeline.contains(r#"data-missing="landing""#)
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    fn walked() -> Series {
        let mut s = Series { trace: "t & <x>.mcap".into(), end_s: 2.0, statuses: 3, ..Series::default() };
        s.phases = vec![
            PhaseSpan { stage: Stage::StartStop, t0_s: 0.0, t1_s: 1.0 },
            PhaseSpan { stage: Stage::One, t0_s: 1.0, t1_s: 2.0 },
        ];
        s.zmp_ref_w_m = vec![(0.0, [0.0, 0.0]), (1.0, [0.05, -0.05]), (2.0, [0.1, -0.08])];
        s.zmp_meas_w_m = vec![(0.0, [0.0, 0.01]), (1.0, [f64::NAN, f64::NAN]), (2.0, [0.1, -0.07])];
        s.margin_m = vec![(0.0, 0.05), (1.0, f64::NAN), (2.0, 0.04)];
        s.pelvis_w_m = vec![(0.0, [0.0, 0.0, 0.8]), (2.0, [0.1, -0.03, 0.79])];
        s.sole_z_m = vec![(0.0, [0.0, 0.0]), (2.0, [0.05, 0.0])];
        s.contact = [vec![(0.0, 1.5)], vec![(0.0, 2.0)]];
        s
    }

    #[test]
    fn each_series_is_named_and_missing_ones_say_so() {
        let s = walked();
        let timeline = timeline_svg(&s, None);
        for name in [
            "zmp_ref_x",
            "zmp_meas_x",
            "zmp_ref_y",
            "margin",
            "pelvis_z",
            "sole_z_left",
            "contact_right",
            "phases",
        ] {
            assert!(timeline.contains(&format!(r#"data-series="{name}""#)), "{name}");
        }
        // The measured ZMP's gap: two runs of one point each, no zero in between.
        assert!(timeline.contains(r#"data-series="zmp_meas_x" data-points="2""#), "{timeline}");
        assert!(timeline.contains(r#"data-missing="balance_offset""#));
        assert!(timeline.contains(r#"data-missing="landing""#));
        assert!(timeline.contains("t &amp; &lt;x&gt;.mcap"), "escaped");
        let with = Series {
            balance_offset_m: Some(vec![(0.0, [0.01, 0.0]), (2.0, [0.0, -0.01])]),
            landing_rad: Some(vec![(0.0, [0.0, 0.0]), (2.0, [0.02, 0.01])]),
            ..walked()
        };
        let timeline = timeline_svg(&with, None);
        assert!(timeline.contains(r#"data-series="balance_offset_y" data-points="2""#));
        assert!(timeline.contains(r#"data-series="landing_pitch" data-points="2""#));
        assert!(!timeline.contains("data-missing"));
        let gait = gait_svg(&s, Some(&Floor::paper_hump(0.05, 0.18)));
        for name in ["zmp_ref", "zmp_meas", "pelvis", "footprints", "floor"] {
            assert!(gait.contains(&format!(r#"data-series="{name}""#)), "{name}");
        }
        assert!(gait.contains(r#"data-floor="hump""#) && gait.contains("<title>hump"), "the hump is drawn");
        assert!(gait.contains(r#"data-axis="x""#) && gait.contains("x (m)"), "axes in metres");
        assert!(gait_svg(&s, None).contains("floor: not in this trace"));
    }
}
