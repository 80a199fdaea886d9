//! `loch-ctrl kin` end to end: the binary's JSON, its round trip and its errors.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_loch-ctrl")).args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn join(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(",")
}

#[test]
fn ik_then_fk_round_trip() {
    let left = [0.05, 0.10, -0.72, 0.05, -0.1, 0.2];
    let right = [-0.04, -0.08, -0.70, -0.02, 0.1, -0.1];
    let (code, out, err) = run(&["kin", "ik", "--left", &join(&left), "--right", &join(&right)]);
    assert_eq!(code, 0, "{err}");
    let ik: serde_json::Value = serde_json::from_str(&out).expect("json");
    let q = numbers(&ik["q"]);
    assert_eq!(q.len(), 14);
    assert_eq!(&q[12..], &[0.0, 0.0]);
    let (code, out, err) = run(&["kin", "fk", "--q", &join(&q)]);
    assert_eq!(code, 0, "{err}");
    let fk: serde_json::Value = serde_json::from_str(&out).expect("json");
    for (key, pose) in [("left", left), ("right", right)] {
        let xyz = numbers(&fk[key]["xyz"]);
        let rpy = numbers(&fk[key]["rpy"]);
        for k in 0..3 {
            assert!((xyz[k] - pose[k]).abs() < 1e-9, "{key} xyz {xyz:?}");
            assert!((rpy[k] - pose[3 + k]).abs() < 1e-9, "{key} rpy {rpy:?}");
        }
    }
    assert_eq!(numbers(&fk["com"]).len(), 3);
}

#[test]
fn errors_exit_2_with_reason() {
    let (code, out, err) =
        run(&["kin", "ik", "--left", "0,0.09,-0.95,0,0,0", "--right", "0,-0.09,-0.7,0,0,0"]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(err.contains("left leg") && err.contains("reaches 0.76 m"), "{err}");
    let (code, _, err) = run(&["kin", "fk", "--q", "0,0,0"]);
    assert_eq!(code, 2);
    assert!(err.contains("expected 14"), "{err}");
    let (code, _, err) = run(&["kin", "fk", "--q", "0,0,0,0,0,0,0,0,0,0,0,0,0,NaN"]);
    assert_eq!(code, 2);
    assert!(err.contains("value 13 is NaN"), "{err}");
    let (code, _, err) =
        run(&["kin", "fk", "--q", "0,0,0,0,0,0,0,0,0,0,0,0,0,0", "--urdf", "/nonexistent.urdf"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent.urdf"), "{err}");
}
