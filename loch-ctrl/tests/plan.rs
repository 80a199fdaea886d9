//! `loch-ctrl plan` end to end: the JSON contract, the CSV per tick, the SVG, bad input.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_loch-ctrl")).args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("loch-ctrl-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    dir.join(name)
}

#[test]
fn json_csv_and_svg() {
    let csv = tmp("walk.csv");
    let svg = tmp("walk.svg");
    let (code, out, err) = run(&[
        "plan",
        "--step-length",
        "0.30",
        "--ssp",
        "0.9",
        "--dsp",
        "0.7",
        "--steps",
        "4",
        "--json",
        "--csv",
        csv.to_str().expect("utf8"),
        "--svg",
        svg.to_str().expect("utf8"),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    for key in [
        "step_length_m",
        "step_width_m",
        "step_height_m",
        "pelvis_height_m",
        "pelvis_lateral_m",
        "ssp_s",
        "dsp_s",
        "turn_rad",
    ] {
        assert!(v["params"][key].is_number(), "params.{key}");
    }
    assert_eq!(v["params"]["step_length_m"], 0.30);
    assert_eq!(v["sole_length_m"], 0.24);
    assert_eq!(v["sole_width_m"], 0.14);
    assert_eq!(v["stable"], true);
    let phases = v["phases"].as_array().expect("phases");
    let numbers: Vec<u64> = phases.iter().map(|p| p["phase"].as_u64().expect("n")).collect();
    assert_eq!(numbers, [0, 2, 3, 4, 1, 2, 3, 4, 0]);
    let mut t = 0.0;
    for p in phases {
        for key in ["index", "kind", "base", "t0_s", "t1_s", "cost", "min_margin_m"] {
            assert!(!p[key].is_null(), "{key}");
        }
        assert_eq!(p["t0_s"].as_f64(), Some(t), "phases follow each other");
        t = p["t1_s"].as_f64().expect("t1");
        let kind = p["kind"].as_str().expect("kind");
        assert_eq!(kind == "ssp", [2, 4].contains(&p["phase"].as_u64().expect("n")));
    }
    let min = phases.iter().map(|p| p["min_margin_m"].as_f64().expect("m")).fold(f64::MAX, f64::min);
    assert_eq!(v["min_margin_m"].as_f64(), Some(min));

    // CSV: the header of the contract, one row per 5 ms tick, evenly spaced, no duplicates.
    let text = std::fs::read_to_string(&csv).expect("csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(&header[..3], ["t_s", "phase", "base"]);
    assert_eq!(header.len(), 3 + 18 + 5 + 14);
    assert_eq!(header[21..26], ["com_x", "com_y", "com_z", "zmp_x", "zmp_y"]);
    assert_eq!(header[39], "q13");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let dt = v["control_period_s"].as_f64().expect("dt");
    assert_eq!(dt, 0.005);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len());
        let t: f64 = r[0].parse().expect("t");
        assert!((t - k as f64 * dt).abs() < 1e-12, "row {k}: t {t}");
        for cell in &r[3..] {
            let x: f64 = cell.parse().expect("number");
            assert!(x.is_finite());
        }
    }
    let last: f64 = rows.last().expect("rows")[0].parse().expect("t");
    assert!((last - t).abs() <= dt, "the rows run to the end of the walk: {last} vs {t}");
    // Full precision: at least one value needs more than 6 decimals.
    assert!(rows.iter().any(|r| r[3].len() > 10));

    let svg = std::fs::read_to_string(&svg).expect("svg");
    assert!(svg.starts_with("<svg") && svg.contains("<path") && svg.matches("<rect").count() > 4);
}

#[test]
fn bad_input_exits_2_with_the_reason() {
    for (args, needle) in [
        (vec!["plan", "--dsp", "-0.5"], "dsp_s = -0.5"),
        (vec!["plan", "--ssp", "NaN"], "ssp_s = NaN"),
        (vec!["plan", "--step-length", "0.9"], "step_length_m = 0.9"),
        (vec!["plan", "--config", "/nonexistent/loch.toml"], "/nonexistent/loch.toml"),
    ] {
        let (code, out, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {out}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn table_by_default() {
    let (code, out, err) = run(&["plan", "--steps", "2"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("min margin") && out.contains("stable"), "{out}");
}

#[test]
fn tune_writes_allowed_sets_with_progress() {
    let out = tmp("sets.toml");
    let (code, stdout, err) =
        run(&["tune", "--step-lengths", "0.1,0.2", "--max-iters", "8", "--out", out.to_str().expect("utf8")]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("2 sets written"), "{stdout}");
    assert!(err.contains("[1/2]") && err.contains("[2/2]"), "progress on stderr: {err}");
    let text = std::fs::read_to_string(&out).expect("written");
    let sets: loch_gait::ParamSets = toml::from_str(&text).expect("reads back");
    assert_eq!(sets.sets.len(), 2);
    for s in &sets.sets {
        assert!(s.min_margin_m >= 0.02, "{s:?}");
    }
    let (code, _, err) = run(&["tune", "--step-lengths", "0.1,abc"]);
    assert_eq!(code, 2);
    assert!(err.contains("`abc` is not a number"), "{err}");
}

#[test]
fn shipped_parameter_sets_are_allowed() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/gait_sets.toml"))
        .expect("file");
    let sets: loch_gait::ParamSets = toml::from_str(&text).expect("parses");
    assert!(!sets.sets.is_empty());
    let model = loch_model::nominal().expect("model");
    for s in &sets.sets {
        let e = loch_gait::evaluate_walk(
            &model,
            loch_gait::PlannerConfig::default(),
            loch_gait::SwingLanding::default(),
            s.params,
            4,
            0.005,
        )
        .expect("plans");
        assert!(e.stable && e.min_margin_m >= 0.02, "{s:?}: {}", e.min_margin_m);
    }
}

#[test]
fn plan_from_parameter_sets() {
    let sets = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/gait_sets.toml");
    let (code, out, err) = run(&["plan", "--step-length", "0.22", "--from-sets", sets, "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    let text = std::fs::read_to_string(sets).expect("sets");
    let parsed: loch_gait::ParamSets = toml::from_str(&text).expect("parses");
    let nearest = parsed.nearest(0.22, 0.0).expect("a set");
    assert_eq!(v["params"]["step_length_m"], 0.22);
    assert_eq!(v["params"]["pelvis_height_m"].as_f64(), Some(nearest.params.pelvis_height_m));
    assert_eq!(v["params"]["pelvis_lateral_m"].as_f64(), Some(nearest.params.pelvis_lateral_m));
    assert_eq!(v["stable"], true);
}

/// A walk the planner would refuse: `plan` prints the plan, says why on stderr, as the
/// planner would, with the nearest allowed set, and exits 1; a stable walk exits 0.
#[test]
fn an_unstable_plan_exits_1_with_the_planners_message() {
    let (code, out, err) =
        run(&["plan", "--steps", "4", "--step-length", "0.29", "--ssp", "0.5", "--dsp", "0.1"]);
    assert_eq!(code, 1, "{err}");
    assert!(out.contains("NOT stable") && out.contains("margin_m"), "the plan is printed: {out}");
    assert!(
        err.starts_with("loch-ctrl: the planner would refuse this walk: ZMP margin -5.7138 m is below [walk] min_zmp_margin_m = 0.01 m in phase "),
        "{err}"
    );
    assert!(err.contains("--ssp 0.9 --dsp 0.7 (or add --from-sets configs/gait_sets.toml)"), "{err}");
    let (code, _, err) =
        run(&["plan", "--steps", "4", "--step-length", "0.25", "--ssp", "1.2", "--dsp", "0.4", "--json"]);
    assert_eq!(code, 1, "{err}");
    for l in ["0.10", "0.30"] {
        let (code, out, err) =
            run(&["plan", "--steps", "4", "--step-length", l, "--ssp", "0.9", "--dsp", "0.7"]);
        assert_eq!(code, 0, "{err}");
        assert!(out.ends_with("stable (the ZMP stays inside the support polygon)\n"), "{out}");
    }
    // The nearest set is taken with --from-sets.
    let sets = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/gait_sets.toml");
    let (code, _, err) = run(&[
        "plan",
        "--steps",
        "4",
        "--step-length",
        "0.29",
        "--ssp",
        "0.5",
        "--dsp",
        "0.1",
        "--from-sets",
        sets,
    ]);
    assert_eq!(code, 0, "{err}");
}
