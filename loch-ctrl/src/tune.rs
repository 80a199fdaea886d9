//! `loch-ctrl tune`: the offline evaluation of Section III.C. For each requested step length
//! (and turn), a Nelder-Mead search (argmin) over the pelvis lateral offset, the pelvis height
//! and, optionally, the phase times, for low J1..J4 over a steady cycle and a large ZMP margin
//! over the whole walk. The sets that stay inside the support polygon with the required margin
//! are written as the collection the on-line planner chooses from.

use anyhow::{Context, bail};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use loch_gait::{GaitLimits, ParamSet, ParamSets, PlannerConfig, SwingLanding, WalkParams, evaluate_walk};
use loch_model::RobotModel;
use std::cell::Cell;
use std::io::Write as _;
use std::path::PathBuf;

/// Options of `loch-ctrl tune`.
#[derive(Debug, clap::Args)]
pub struct TuneArgs {
    /// Step lengths to find parameter sets for (m), comma-separated.
    #[arg(long, default_value = "0.05,0.10,0.15,0.20,0.25,0.30")]
    pub step_lengths: String,
    /// Turns per step to find sets for (rad), comma-separated.
    #[arg(long, default_value = "0", allow_hyphen_values = true)]
    pub turns: String,
    /// Also search the SSP and DSP times (else they stay as configured).
    #[arg(long)]
    pub search_times: bool,
    /// Smallest ZMP margin a set must keep over the whole walk (m).
    #[arg(long, default_value_t = 0.02)]
    pub min_margin: f64,
    /// Pelvis heights the search may use (m), `min,max`: keep the knees bent, away from the
    /// stretched-leg singularity the cost would otherwise drift towards.
    #[arg(long, default_value = "0.62,0.74")]
    pub pelvis_height_range: String,
    /// Iterations of the search per set.
    #[arg(long, default_value_t = 80)]
    pub max_iters: u64,
    /// Configuration file (default: the built-in configs/loch.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where to write the collection.
    #[arg(long, default_value = "configs/gait_sets.toml")]
    pub out: PathBuf,
}

/// Weight of the margin shortfall against the cost (m² s per m).
const MARGIN_WEIGHT: f64 = 1.0;
/// Cost of a parameter set that cannot be planned at all.
const INFEASIBLE: f64 = 1e3;

struct Problem<'a> {
    model: &'a RobotModel,
    limits: GaitLimits,
    planner: PlannerConfig,
    landing: SwingLanding,
    base: WalkParams,
    search_times: bool,
    min_margin_m: f64,
    pelvis_height_range_m: (f64, f64),
    dt_s: f64,
    evaluations: Cell<u64>,
}

impl Problem<'_> {
    fn params(&self, x: &[f64]) -> WalkParams {
        let mut p = self.base;
        p.pelvis_lateral_m = x[0];
        p.pelvis_height_m = x[1];
        if self.search_times {
            p.ssp_s = x[2];
            p.dsp_s = x[3];
        }
        p
    }

    /// J over one steady cycle and the smallest margin of the whole walk.
    fn evaluate(&self, p: &WalkParams) -> Option<(f64, f64)> {
        let (lo, hi) = self.pelvis_height_range_m;
        if !(lo..=hi).contains(&p.pelvis_height_m) {
            return None;
        }
        p.validate(&self.limits).ok()?;
        let e = evaluate_walk(self.model, self.planner, self.landing, *p, 4, self.dt_s).ok()?;
        // Four swings: start, 2, 3, 4, 1, 2, 3, 4 (closing), stop: phases 2..=5 are steady.
        let cycle: f64 = e.phases.get(2..6)?.iter().map(|r| r.cost_m2_s).sum();
        Some((cycle, e.min_margin_m))
    }
}

/// The search's view of a [`Problem`] (argmin takes its problem by value).
struct Search<'a, 'm>(&'a Problem<'m>);

impl CostFunction for Search<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> Result<f64, argmin::core::Error> {
        let p = self.0;
        p.evaluations.set(p.evaluations.get() + 1);
        Ok(match p.evaluate(&p.params(x)) {
            Some((j, margin)) => j + MARGIN_WEIGHT * (p.min_margin_m - margin).max(0.0),
            None => INFEASIBLE,
        })
    }
}

fn numbers(text: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .map(|s| {
            let v: f64 = s.trim().parse().with_context(|| format!("{what}: `{s}` is not a number"))?;
            if !v.is_finite() {
                bail!("{what}: {v} is not finite");
            }
            Ok(v)
        })
        .collect()
}

/// Runs the search, writes the collection, returns a summary to print. Progress goes to
/// stderr as it runs.
pub fn run(args: &TuneArgs) -> anyhow::Result<String> {
    let loaded = loch_config::load(args.config.as_deref())?;
    let limits = GaitLimits::from_model(&loaded.model);
    let lengths = numbers(&args.step_lengths, "--step-lengths")?;
    let turns = numbers(&args.turns, "--turns")?;
    let range = numbers(&args.pelvis_height_range, "--pelvis-height-range")?;
    let [lo, hi] = range[..] else { bail!("--pelvis-height-range: expected min,max") };
    if lo > hi {
        bail!("--pelvis-height-range: min {lo} > max {hi}");
    }
    let mut sets = ParamSets::default();
    let mut refused = Vec::new();
    let total = lengths.len() * turns.len();
    let mut done = 0;
    for &turn in &turns {
        for &length in &lengths {
            done += 1;
            let mut base = WalkParams { step_length_m: length, turn_rad: turn, ..loaded.config.walk.params };
            base.pelvis_height_m = base.pelvis_height_m.clamp(lo, hi);
            base.validate(&limits).with_context(|| format!("step length {length} m, turn {turn} rad"))?;
            let problem = Problem {
                model: &loaded.model,
                limits,
                planner: loaded.config.planner,
                landing: loaded.config.landing.swing(),
                base,
                search_times: args.search_times,
                min_margin_m: args.min_margin,
                pelvis_height_range_m: (lo, hi),
                dt_s: loaded.config.timing.control_period_s(),
                evaluations: Cell::new(0),
            };
            let x0 = if args.search_times {
                vec![base.pelvis_lateral_m, base.pelvis_height_m, base.ssp_s, base.dsp_s]
            } else {
                vec![base.pelvis_lateral_m, base.pelvis_height_m]
            };
            let steps = [0.005, -0.03, 0.15, 0.1];
            let mut simplex = vec![x0.clone()];
            for k in 0..x0.len() {
                let mut v = x0.clone();
                v[k] += steps[k];
                simplex.push(v);
            }
            let solver = NelderMead::new(simplex).with_sd_tolerance(1e-9)?;
            let result =
                Executor::new(Search(&problem), solver).configure(|s| s.max_iters(args.max_iters)).run()?;
            let best = result.state().get_best_param().cloned().unwrap_or(x0);
            let params = problem.params(&best);
            let evaluations = problem.evaluations.get();
            match problem.evaluate(&params) {
                Some((cost, margin)) if margin >= args.min_margin => {
                    eprintln!(
                        "[{done}/{total}] l_s {length} m, turn {turn} rad: m_p {:.4} m, h_p {:.4} m, ssp {:.3} s, dsp {:.3} s, J {cost:.4e} m² s, margin {margin:.4} m ({evaluations} evaluations)",
                        params.pelvis_lateral_m, params.pelvis_height_m, params.ssp_s, params.dsp_s
                    );
                    sets.sets.push(ParamSet { cost_m2_s: cost, min_margin_m: margin, params });
                }
                other => {
                    let margin = other.map_or(f64::NAN, |(_, m)| m);
                    eprintln!(
                        "[{done}/{total}] l_s {length} m, turn {turn} rad: no set keeps the margin {} m (best {margin:.4} m)",
                        args.min_margin
                    );
                    refused.push((length, turn, margin));
                }
            }
            let _ = std::io::stderr().flush();
        }
    }
    let mut text = String::from(
        "# Allowed walking parameter sets, written by `loch-ctrl tune` (the offline evaluation of\n\
         # the paper's III.C): for each step length, the pelvis offset and height (and, with\n\
         # --search-times, the phase times) with the lowest J1+J2+J3+J4 over a steady cycle that keep\n\
         # the cart-table ZMP inside the support polygon with the margin asked for. Units: m, s, rad.\n\n",
    );
    text.push_str(&toml::to_string(&sets)?);
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    let mut summary = format!("{} sets written to {}", sets.sets.len(), args.out.display());
    for (l, t, m) in refused {
        summary.push_str(&format!("\nrefused: l_s {l} m, turn {t} rad (best margin {m:.4} m)"));
    }
    Ok(summary)
}
