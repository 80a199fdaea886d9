//! `loch-ctrl demo`: the simulated robot walking, with a summary, a plot and progress.

use crate::plan::{add_footprint, svg_paths};
use anyhow::{Context, bail};
use loch_gait::PhaseKind;
use loch_model::{Side, vec6_from_iso};
use loch_sim::{Floor, RunOptions, SimConfig, TickLog};
use std::io::{IsTerminal, Write as _};
use std::path::PathBuf;

/// Options of `loch-ctrl demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Steps (swings) to walk, the last bringing the feet together.
    #[arg(long, default_value_t = 6)]
    pub steps: u32,
    /// The floor: flat, hump (the paper's 1 cm hump with a tilted top), steps, slope, or a
    /// height-map CSV file.
    #[arg(long, default_value = "hump")]
    pub floor: String,
    /// Step length l_s (m); the hump is placed under the left foot's second landing.
    #[arg(long, default_value_t = 0.15)]
    pub step_length: f64,
    /// Where to write summary.json, gait.svg and trace.mcap.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Switch the balance controller off.
    #[arg(long)]
    pub no_balance: bool,
    /// Switch the landing controller off (single support ends on time, not on contact).
    #[arg(long)]
    pub no_landing: bool,
    /// Plan relative to the real foot after a landing, not the imaginary foot.
    #[arg(long)]
    pub no_imaginary_foot: bool,
    /// Run the modules in one process in simulated time.
    #[arg(long)]
    pub lockstep: bool,
    /// Configuration file (default: the built-in configs/loch.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// The URDF the run used, as text.
fn urdf_text(config: Option<&std::path::Path>, c: &loch_config::LochConfig) -> anyhow::Result<String> {
    Ok(match config {
        Some(file) => {
            let path = file.parent().unwrap_or(std::path::Path::new(".")).join(&c.robot.urdf);
            std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?
        }
        None => loch_model::NOMINAL_URDF.to_string(),
    })
}

/// Runs the demo; returns the summary JSON to print.
pub fn run(args: &DemoArgs) -> anyhow::Result<String> {
    if !args.lockstep {
        bail!(
            "the multi-process demo needs the sensor, planner and CAN daemons, which are not built yet; \
             run `loch-ctrl demo --lockstep` for the same modules in one process"
        );
    }
    let loaded = loch_config::load(args.config.as_deref())?;
    let mut params = loaded.config.walk;
    params.step_length_m = args.step_length;
    params.validate(&loch_gait::GaitLimits::from_model(&loaded.model))?;
    let mut control = loaded.config.control;
    control.balance &= !args.no_balance;
    control.landing &= !args.no_landing;
    let mut planner = loaded.config.planner;
    planner.imaginary_foot &= !args.no_imaginary_foot;
    let floor = Floor::by_name(&args.floor, params.step_length_m, params.step_width_m)?;
    let opts = RunOptions {
        steps: args.steps,
        params,
        control,
        planner,
        sim: SimConfig::default(),
        period_s: loaded.config.timing.control_period_s(),
        floor,
        settle_s: 0.5,
        max_duration_s: 20.0 + 2.0 * f64::from(args.steps) * (params.ssp_s + params.dsp_s),
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    // The trace carries the robot and the configuration as they ran, for replay.
    let effective = loch_config::LochConfig { walk: params, control, planner, ..loaded.config.clone() };
    let mut recorder = loch_sim::trace::Recorder::create(
        &args.out.join("trace.mcap"),
        &urdf_text(args.config.as_deref(), &loaded.config)?,
        &toml::to_string(&effective)?,
    )?;
    let mut record_error = None;
    let tty = std::io::stderr().is_terminal();
    let mut last_phase = None;
    let mut feet = Vec::new();
    let mut pelvis = Vec::new();
    let mut zmp = Vec::new();
    let summary = loch_sim::run(&loaded.model, &opts, |log: &TickLog| {
        if record_error.is_none()
            && let Err(e) = recorder.tick(log)
        {
            record_error = Some(e);
        }
        let st = &log.output.status;
        pelvis.push((log.truth.w_from_pv.translation.x, log.truth.w_from_pv.translation.y));
        zmp.push((log.truth.zmp_w_m.x, log.truth.zmp_w_m.y));
        if st.phase.kind() == PhaseKind::Dsp {
            for side in Side::BOTH {
                let p = vec6_from_iso(&log.truth.w_from_foot[side.index()]);
                add_footprint(&mut feet, (p[0], p[1], p[5]));
            }
        }
        if last_phase != Some(st.phase) {
            last_phase = Some(st.phase);
            let line = format!(
                "t {:6.2} s  {:8}  phase {}  step {}/{}  margin {:+.4} m",
                log.t_s,
                st.state.name(),
                st.phase.number(),
                st.steps_done,
                opts.steps,
                log.truth.zmp_margin_m
            );
            let mut err = std::io::stderr();
            let _ = if tty { write!(err, "\r{line}") } else { writeln!(err, "{line}") };
        }
    })?;
    if tty {
        eprintln!();
    }
    if let Some(e) = record_error {
        return Err(e).context("recording trace.mcap");
    }
    recorder.finish(&summary).context("finishing trace.mcap")?;
    let json = serde_json::to_string_pretty(&summary)?;
    std::fs::write(args.out.join("summary.json"), &json).context("writing summary.json")?;
    let sole = loaded.model.sole(Side::Left);
    let title = format!(
        "LOCH on the {} floor: pelvis (solid), ZMP (dashed); {} of {} steps{}",
        summary.floor,
        summary.steps_completed,
        summary.steps_requested,
        summary.fall_reason.as_deref().map(|r| format!(", fell: {r}")).unwrap_or_default()
    );
    std::fs::write(
        args.out.join("gait.svg"),
        svg_paths(&feet, &pelvis, &zmp, sole.length_m, sole.width_m, &title),
    )
    .context("writing gait.svg")?;
    Ok(json)
}
