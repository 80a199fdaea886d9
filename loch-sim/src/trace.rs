//! Traces of the simulated runs, and replay: the planning-and-control core run again in
//! lockstep on the recorded sensor frames and joint states, its commands compared with the
//! recorded ones.
//!
//! A lockstep run records, per control tick and at that tick's time: the walk request (when
//! one is made), the sensor frame and the joint state the core read, the joint command it
//! wrote, its status, and the simulated robot's ground truth (`loch/sim/state`, as
//! `loch-sim run` publishes it); the URDF and the configuration go into the file as
//! attachments `loch.urdf` and `loch.toml`, and the run's summary as metadata.
//!
//! A lockstep run stops at the tick whose sensing found the fall, so the ground truth of a tick
//! is written one tick late (at its own log time) and the last one by [`Recorder::finish`],
//! which marks it fallen with the summary's reason when the run ended in a fall.

use crate::lockstep::TickLog;
use loch_control::{ControlState, Controller, JointFeedback, SensorSample};
use loch_gait::WalkParams;
use loch_model::{JointVector, RobotModel};
use loch_trace::{
    CommandRecord, JointStateRecord, Record, SensorRecord, SensorSource, SimStateRecord, StatusRecord, Topic,
    TraceError, TraceOptions, TraceReader, TraceWriter, WalkAction, WalkParamsRecord, WalkRecord,
};
use nalgebra::Vector6;
use serde::Serialize;
use std::path::Path;

/// Why a trace could not be written or replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The trace file.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// An attachment the replay needs is missing or unusable.
    #[error("{file}: {what}")]
    Content {
        /// The file.
        file: String,
        /// What is wrong.
        what: String,
    },
    /// The controller could not be set up from the trace's model and configuration.
    #[error(transparent)]
    Control(#[from] loch_control::ControlError),
}

/// Records a lockstep run to MCAP.
pub struct Recorder {
    writer: TraceWriter,
    seq: u64,
    /// The last tick's ground truth and its log time (ns), not written yet: whether the robot
    /// fell at that tick is known only when the next tick comes or the run ends.
    truth: Option<(u64, SimStateRecord)>,
    /// Deepest sole point below the floor over the ticks so far (m).
    max_penetration_m: f64,
}

fn params_record(p: &WalkParams) -> WalkParamsRecord {
    WalkParamsRecord {
        step_length_m: p.step_length_m,
        step_width_m: p.step_width_m,
        step_height_m: p.step_height_m,
        pelvis_height_m: p.pelvis_height_m,
        pelvis_lateral_m: p.pelvis_lateral_m,
        ssp_s: p.ssp_s,
        dsp_s: p.dsp_s,
        turn_rad: p.turn_rad,
    }
}

/// The walking parameters of a recorded request. A value the request left out is NaN in the
/// trace (`loch-ctrl record` writes the requests of `loch-ctrl walk` so): it keeps the
/// configured one, as the planner did.
fn params_from(p: &WalkParamsRecord, configured: &WalkParams) -> WalkParams {
    let pick = |recorded: f64, configured: f64| if recorded.is_nan() { configured } else { recorded };
    WalkParams {
        step_length_m: pick(p.step_length_m, configured.step_length_m),
        step_width_m: pick(p.step_width_m, configured.step_width_m),
        step_height_m: pick(p.step_height_m, configured.step_height_m),
        pelvis_height_m: pick(p.pelvis_height_m, configured.pelvis_height_m),
        pelvis_lateral_m: pick(p.pelvis_lateral_m, configured.pelvis_lateral_m),
        ssp_s: pick(p.ssp_s, configured.ssp_s),
        dsp_s: pick(p.dsp_s, configured.dsp_s),
        turn_rad: pick(p.turn_rad, configured.turn_rad),
    }
}

impl Recorder {
    /// A new trace at `path` (replaced if it exists) with the URDF and configuration inside.
    pub fn create(path: &Path, urdf: &str, config_toml: &str) -> Result<Self, ReplayError> {
        let mut writer =
            TraceWriter::create(path, TraceOptions { overwrite: true, ..TraceOptions::default() })?;
        writer.attach("loch.urdf", "application/xml", urdf.as_bytes())?;
        writer.attach("loch.toml", "application/toml", config_toml.as_bytes())?;
        Ok(Self { writer, seq: 0, truth: None, max_penetration_m: 0.0 })
    }

    /// The ground truth of a tick, as `loch-sim run` publishes it (penetration at least 0),
    /// but with the margin unclamped. Not fallen: see [`Recorder::finish`].
    fn sim_state(&mut self, seq: u64, log: &TickLog) -> SimStateRecord {
        let truth = &log.truth;
        let penetration_m = truth.penetration_m[0].max(truth.penetration_m[1]).max(0.0);
        self.max_penetration_m = self.max_penetration_m.max(penetration_m);
        let pelvis = truth.w_from_pv.translation;
        SimStateRecord {
            seq,
            t_ns: log.t_ns,
            zmp: [truth.zmp_w_m.x, truth.zmp_w_m.y],
            com: [truth.com_w_m.x, truth.com_w_m.y, truth.com_w_m.z],
            pelvis: [pelvis.x, pelvis.y, pelvis.z],
            zmp_margin_m: truth.zmp_margin_m,
            penetration_m,
            max_penetration_m: self.max_penetration_m,
            fallen: false,
            fall: None,
        }
    }

    /// Records one tick (and the ground truth of the tick before).
    pub fn tick(&mut self, log: &TickLog) -> Result<(), ReplayError> {
        self.seq += 1;
        let (seq, t) = (self.seq, log.t_ns);
        // The run went on past the tick before, so the robot had not fallen there.
        if let Some((t_before, truth)) = self.truth.take() {
            self.writer.write(Topic::SimState, t_before, t_before, &truth)?;
        }
        if let Some((steps, params)) = log.walk {
            let w =
                WalkRecord { seq, t_ns: t, action: WalkAction::Walk, params: params_record(&params), steps };
            self.writer.write(Topic::Walk, t, t, &w)?;
        }
        let s = &log.sensor;
        let sensor = SensorRecord {
            seq,
            t_ns: t,
            source: SensorSource::Sim,
            ft_left: s.ft[0].into(),
            ft_right: s.ft[1].into(),
            sole_left: s.sole_n[0],
            sole_right: s.sole_n[1],
            gyro_rpy: s.gyro_rpy_rad,
            gyro_rate: s.gyro_rate_rad_s,
        };
        self.writer.write(Topic::Sensor, t, t, &sensor)?;
        let j = &log.joints;
        let mut q = [0.0; 14];
        q.copy_from_slice(j.q.as_slice());
        let js = JointStateRecord {
            seq,
            t_ns: t,
            q,
            fault_code: j.fault_code,
            buffer_fill: log.buffer_fill,
            period_ns: log.period_ns,
        };
        self.writer.write(Topic::JointState, t, t, &js)?;
        let mut cq = [0.0; 14];
        cq.copy_from_slice(log.output.q.as_slice());
        self.writer.write(Topic::Command, t, t, &CommandRecord { seq, t_ns: t, sensor_seq: seq, q: cq })?;
        let st = &log.output.status;
        let status = StatusRecord {
            seq,
            t_ns: t,
            state: match st.state {
                ControlState::Standing => loch_trace::ControlState::Standing,
                ControlState::Walking => loch_trace::ControlState::Walking,
                ControlState::Stopping => loch_trace::ControlState::Stopping,
                ControlState::Fault => loch_trace::ControlState::Fault,
            },
            phase: st.phase.number(),
            support: match st.phase.base() {
                loch_model::Side::Left => loch_trace::Support::Left,
                loch_model::Side::Right => loch_trace::Support::Right,
            },
            zmp_ref: [st.zmp_ref_m.x, st.zmp_ref_m.y],
            zmp_meas: [st.zmp_meas_m.x, st.zmp_meas_m.y],
            com: [st.com_m.x, st.com_m.y, st.com_m.z],
            zmp_margin_m: st.zmp_margin_m,
            steps_done: st.steps_done,
            last_fault: st.fault.map(|f| f.to_string()),
        };
        self.writer.write(Topic::Status, t, t, &status)?;
        let truth = self.sim_state(seq, log);
        self.truth = Some((t, truth));
        Ok(())
    }

    /// Writes the last tick's ground truth (fallen, with the summary's reason, when the run
    /// ended in a fall: a lockstep run stops at the tick that found it), the run's summary as
    /// metadata, and closes the file.
    pub fn finish(mut self, summary: &crate::Summary) -> Result<(), ReplayError> {
        if let Some((t, mut truth)) = self.truth.take() {
            truth.fallen = summary.fell;
            truth.fall = if summary.fell { summary.fall_reason.clone() } else { None };
            self.writer.write(Topic::SimState, t, t, &truth)?;
        }
        let json = serde_json::to_string(summary)
            .map_err(|e| ReplayError::Content { file: "summary".into(), what: e.to_string() })?;
        let entries = std::collections::BTreeMap::from([("json".to_string(), json)]);
        self.writer.write_metadata("summary", &entries)?;
        self.writer.finish()?;
        Ok(())
    }
}

/// What `loch-sim replay --json` prints.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReplayReport {
    /// Commands recomputed and compared.
    pub commands_compared: u64,
    /// Largest difference between a recomputed and a recorded joint command (rad).
    pub max_deviation_rad: f64,
    /// When the first recomputed command differed from the recorded one (s); none if never.
    pub first_divergence_t_s: Option<f64>,
}

fn attachment<'a>(reader: &'a TraceReader, file: &str, name: &str) -> Result<&'a str, ReplayError> {
    let a = reader
        .attachment(name)
        .ok_or_else(|| ReplayError::Content { file: file.into(), what: format!("no `{name}` attachment") })?;
    std::str::from_utf8(&a.data)
        .map_err(|_| ReplayError::Content { file: file.into(), what: format!("`{name}` is not UTF-8") })
}

/// Replays a trace in lockstep: the core, built from the URDF and configuration inside the
/// trace, reads the recorded sensor frames and joint states and serves the recorded walk
/// requests; each command it computes is compared with the recorded one.
pub fn replay(path: &Path, control_period_s: Option<f64>) -> Result<ReplayReport, ReplayError> {
    let file = path.display().to_string();
    let reader = TraceReader::open(path)?;
    reader.require_complete()?;
    let urdf = attachment(&reader, &file, "loch.urdf")?;
    let toml = attachment(&reader, &file, "loch.toml")?;
    let model = RobotModel::from_urdf_str(urdf, format!("{file}#loch.urdf"))
        .map_err(|e| ReplayError::Content { file: file.clone(), what: e.to_string() })?;
    // A trace recorded before the `[landing]` section carries the old layout.
    let upgraded = loch_config::upgrade_old_layout(toml);
    let toml = upgraded.as_deref().unwrap_or(toml);
    let config = loch_config::LochConfig::from_toml(toml, Path::new(&format!("{file}#loch.toml")))
        .map_err(|e| ReplayError::Content { file: file.clone(), what: e.to_string() })?;
    let period = control_period_s.unwrap_or_else(|| config.timing.control_period_s());
    let period = ((period * 1e9).round() as u64) as f64 * 1e-9;
    replay_with(&reader, model, &config, period)
}

fn replay_with(
    reader: &TraceReader,
    model: RobotModel,
    config: &loch_config::LochConfig,
    period_s: f64,
) -> Result<ReplayReport, ReplayError> {
    let params = config.walk.params;
    let mut controller =
        Controller::new(model, config.control, config.landing, config.planner, params, period_s, 0.0)?
            .with_min_zmp_margin(config.walk.min_zmp_margin_m)?;
    let mut sensor: Option<SensorSample> = None;
    let mut joints: Option<JointFeedback> = None;
    let mut report =
        ReplayReport { commands_compared: 0, max_deviation_rad: 0.0, first_divergence_t_s: None };
    for m in reader.messages()? {
        let m = m?;
        let t = m.log_time_ns as f64 * 1e-9;
        match m.record {
            Record::Walk(w) if w.action == WalkAction::Walk => {
                let steps = (w.steps > 0).then_some(w.steps);
                let _ = controller.walk(t, steps, Some(params_from(&w.params, &params)));
            }
            Record::Walk(w) if w.action == WalkAction::Stop => controller.stop(),
            Record::Sensor(s) => {
                sensor = Some(SensorSample {
                    t_s: s.t_ns as f64 * 1e-9,
                    ft: [Vector6::from(s.ft_left), Vector6::from(s.ft_right)],
                    sole_n: [s.sole_left, s.sole_right],
                    gyro_rpy_rad: s.gyro_rpy,
                    gyro_rate_rad_s: s.gyro_rate,
                });
            }
            Record::JointState(j) => {
                joints = Some(JointFeedback {
                    t_s: j.t_ns as f64 * 1e-9,
                    q: JointVector::from(j.q),
                    fault_code: j.fault_code,
                    command_latency_s: f64::from(j.buffer_fill) * (j.period_ns as f64 * 1e-9),
                });
            }
            Record::Command(c) => {
                let (Some(s), Some(j)) = (&sensor, &joints) else { continue };
                let out = controller.tick(t, s, j);
                report.commands_compared += 1;
                let dev = out.q.iter().zip(c.q.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                let differs = out.q.iter().zip(c.q.iter()).any(|(a, b)| a.to_bits() != b.to_bits());
                report.max_deviation_rad =
                    report.max_deviation_rad.max(if dev.is_nan() { f64::INFINITY } else { dev });
                if differs && report.first_divergence_t_s.is_none() {
                    report.first_divergence_t_s = Some(t);
                }
            }
            _ => {}
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use loch_control::{ControlConfig, LandingConfig};
    use loch_gait::PlannerConfig;

    #[test]
    fn parameters_left_out_keep_the_configured_ones() {
        let configured = WalkParams::default();
        let mut recorded = params_record(&configured);
        recorded.step_length_m = 0.05;
        recorded.ssp_s = f64::NAN;
        recorded.turn_rad = f64::NAN;
        let p = params_from(&recorded, &configured);
        assert_eq!(p.step_length_m, 0.05);
        assert_eq!((p.ssp_s, p.turn_rad), (configured.ssp_s, configured.turn_rad));
        assert_eq!(params_from(&params_record(&configured), &configured), configured);
    }

    /// Runs a walk in lockstep into a trace; returns the summary and the trace's sim states.
    fn recorded(name: &str, floor: &str, steps: u32, on: bool) -> (crate::Summary, Vec<SimStateRecord>) {
        let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
        let opts = crate::RunOptions {
            steps,
            params,
            control: ControlConfig { balance: on, ..ControlConfig::default() },
            landing: LandingConfig { enabled: on, ..LandingConfig::default() },
            planner: PlannerConfig { imaginary_foot: on, ..PlannerConfig::default() },
            sim: crate::SimConfig::default(),
            period_s: 0.005,
            floor: crate::Floor::by_name(floor, params.step_length_m, params.step_width_m).expect("floor"),
            settle_s: 0.5,
            max_duration_s: 30.0,
            actuation_delay_periods: 0,
            min_zmp_margin_m: loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
            engine: crate::Engine::Kinematic,
            urdf: loch_model::NOMINAL_URDF.to_string(),
        };
        let model = loch_model::nominal().expect("model");
        let dir = std::env::temp_dir().join(format!("loch-sim-trace-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let path = dir.join("trace.mcap");
        let mut recorder = Recorder::create(&path, "<robot name=\"loch\"/>", "").expect("create");
        let mut failed = None;
        let summary = crate::run(&model, &opts, |log| {
            if let Err(e) = recorder.tick(log)
                && failed.is_none()
            {
                failed = Some(e);
            }
        })
        .expect("runs");
        assert!(failed.is_none(), "{failed:?}");
        recorder.finish(&summary).expect("finish");
        let reader = TraceReader::open(&path).expect("open");
        reader.require_complete().expect("complete");
        let commands = reader.channel(Topic::Command).expect("commands").message_count;
        let channel = reader.channel(Topic::SimState).expect("a loch/sim/state channel");
        assert_eq!(channel.schema_name, "loch.SimState");
        assert_eq!(channel.message_count, commands, "one ground truth per tick");
        let states: Vec<SimStateRecord> = reader
            .messages()
            .expect("messages")
            .filter_map(|m| m.expect("decodes").record.as_sim_state().cloned())
            .collect();
        std::fs::remove_dir_all(&dir).ok();
        (summary, states)
    }

    /// A run with commands in flight to the drives records the buffer's fill and period in the
    /// joint state, so that the replay gives the controller the same command latency (and the
    /// same landing gains): the commands come out bit for bit.
    #[test]
    fn a_run_behind_the_actuation_buffer_replays_bit_for_bit() {
        let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
        let config = loch_config::LochConfig {
            walk: loch_config::WalkSection { params, ..Default::default() },
            landing: LandingConfig {
                fraction: 0.55,
                approach_m: 0.02,
                descent_m_s: 0.04,
                ..LandingConfig::default()
            },
            ..loch_config::LochConfig::default()
        };
        let opts = crate::RunOptions {
            steps: 3,
            params,
            control: config.control,
            landing: config.landing,
            planner: config.planner,
            sim: crate::SimConfig {
                contact: crate::ContactModel::Settled,
                force_bandwidth_hz: 3.0,
                ..Default::default()
            },
            period_s: config.timing.control_period_s(),
            floor: crate::Floor::by_name("hump", params.step_length_m, params.step_width_m).expect("floor"),
            settle_s: 0.5,
            max_duration_s: 30.0,
            actuation_delay_periods: 12,
            min_zmp_margin_m: loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
            engine: crate::Engine::Kinematic,
            urdf: loch_model::NOMINAL_URDF.to_string(),
        };
        let model = loch_model::nominal().expect("model");
        let dir = std::env::temp_dir().join(format!("loch-sim-trace-{}-delay", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let path = dir.join("trace.mcap");
        let toml = toml::to_string(&config).expect("toml");
        let mut recorder = Recorder::create(&path, loch_model::NOMINAL_URDF, &toml).expect("create");
        let mut landing_seen = false;
        let summary = crate::run(&model, &opts, |log| {
            recorder.tick(log).expect("recorded");
            landing_seen |= log.output.status.landing_active;
        })
        .expect("runs");
        recorder.finish(&summary).expect("finish");
        assert!(landing_seen && !summary.fell && summary.steps_completed == 3, "{summary:?}");
        let report = replay(&path, None).expect("replays");
        std::fs::remove_dir_all(&dir).ok();
        assert!(report.commands_compared > 200, "{report:?}");
        assert_eq!(report.max_deviation_rad, 0.0, "{report:?}");
        assert_eq!(report.first_divergence_t_s, None);
    }

    fn check(summary: &crate::Summary, states: &[SimStateRecord]) {
        assert_eq!(states.len() as u64, summary.cycles);
        assert!(states.iter().enumerate().all(|(i, s)| s.seq == i as u64 + 1), "gap-free");
        assert!(states.windows(2).all(|w| w[0].t_ns < w[1].t_ns));
        let (last, before) = states.split_last().expect("ticks");
        assert!(before.iter().all(|s| !s.fallen && s.fall.is_none()), "a run stops at its fall");
        assert_eq!(last.fallen, summary.fell);
        assert_eq!(last.fall, summary.fall_reason);
        assert_eq!(last.max_penetration_m, summary.max_penetration_m);
        let deepest = states.iter().map(|s| s.penetration_m).fold(0.0, f64::max);
        assert_eq!(last.max_penetration_m, deepest);
        assert!(states.iter().all(|s| s.com[2] > 0.3 && s.pelvis[2] > 0.3), "heights in {{W}}");
    }

    #[test]
    fn lockstep_traces_hold_the_ground_truth() {
        let (flat, states) = recorded("flat", "flat", 2, true);
        assert!(!flat.fell, "{flat:?}");
        check(&flat, &states);
        assert!(states.iter().all(|s| s.zmp_margin_m.is_nan() || s.zmp_margin_m.abs() < 1.0));
        // Without the controllers the hump is a fall (tests/data/hump-off.mcap); whether or not
        // it is, the last tick says what the summary says.
        let (off, states) = recorded("hump-off", "hump", 4, false);
        eprintln!("controllers off: {off:?}, last {:?}", states.last());
        check(&off, &states);
        if off.fell {
            assert!(states.last().and_then(|s| s.fall.as_deref()).is_some_and(|f| !f.is_empty()), "{off:?}");
        }
    }
}
