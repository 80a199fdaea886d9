//! The URDF loader: the nominal file loads, and each kind of bad file gets its own message.

use loch_model::{ModelError, NOMINAL_URDF, RobotModel, Side};
use proptest::prelude::*;

/// The nominal URDF with `from` replaced by `to` inside the element that starts with `start`.
fn edit(start: &str, from: &str, to: &str) -> String {
    let begin = NOMINAL_URDF.find(start).unwrap_or_else(|| panic!("no {start}"));
    let end_tag = if start.starts_with("<joint") { "</joint>" } else { "</link>" };
    let end = begin + NOMINAL_URDF[begin..].find(end_tag).expect("closing tag");
    let block = &NOMINAL_URDF[begin..end];
    assert!(block.contains(from), "{from} not in {block}");
    format!("{}{}{}", &NOMINAL_URDF[..begin], block.replacen(from, to, 1), &NOMINAL_URDF[end..])
}

fn load(text: &str) -> Result<RobotModel, ModelError> {
    RobotModel::from_urdf_str(text, "test.urdf")
}

fn message(text: &str) -> String {
    let err = load(text).expect_err("must be refused");
    let msg = err.to_string();
    assert!(msg.starts_with("test.urdf: "), "names the file: {msg}");
    msg
}

#[test]
fn nominal_loads() {
    let m = load(NOMINAL_URDF).expect("nominal loads");
    assert_eq!(m.name, "loch");
    let sole = m.sole(Side::Left);
    assert!((sole.length_m - 0.24).abs() < 1e-12);
    assert!((sole.width_m - 0.14).abs() < 1e-12);
    assert!((sole.ankle_height_m() - 0.10).abs() < 1e-12);
    assert!((m.leg(Side::Right).hip_pv_m.y + 0.09).abs() < 1e-12);
    // Standing straight, the top of the head is at 1.8 m: sole 0.10 + shank and thigh 0.76 +
    // hip 0.08 below the pelvis + waist 0.10 + trunk and head 0.76.
    let standing = 0.10 + 0.76 + 0.08 + 0.10 + 0.76;
    assert!((standing - 1.8f64).abs() < 1e-12);
}

#[test]
fn file_errors() {
    let err = RobotModel::from_urdf_file("/nonexistent/loch.urdf").expect_err("missing file");
    assert!(err.to_string().contains("/nonexistent/loch.urdf"), "{err}");
    let msg = message("<robot name=\"x\"><link name=");
    assert!(msg.contains("not a valid URDF"), "{msg}");
}

#[test]
fn missing_joint() {
    let text = edit("<joint name=\"l_knee\"", "type=\"revolute\"", "type=\"fixed\"").replacen(
        "<joint name=\"l_knee\"",
        "<joint name=\"l_knee_renamed\"",
        1,
    );
    let msg = message(&text);
    assert!(msg.contains("joint `l_knee` is missing"), "{msg}");
}

#[test]
fn extra_joint() {
    let text = edit("<joint name=\"l_sole_joint\"", "type=\"fixed\"", "type=\"continuous\"");
    let msg = message(&text);
    assert!(msg.contains("`l_sole_joint` is not one of the 14 walking joints"), "{msg}");
}

#[test]
fn wrong_axis() {
    let text = edit("<joint name=\"r_knee\"", "<axis xyz=\"0 1 0\"/>", "<axis xyz=\"1 0 0\"/>");
    let msg = message(&text);
    assert!(msg.contains("`r_knee` has axis [1.0, 0.0, 0.0], expected [0.0, 1.0, 0.0]"), "{msg}");
    // A missing axis defaults to x in URDF: wrong for the hip yaw.
    let text = edit("<joint name=\"l_hip_yaw\"", "<axis xyz=\"0 0 1\"/>", "");
    let msg = message(&text);
    assert!(msg.contains("`l_hip_yaw` has axis [1.0, 0.0, 0.0]"), "{msg}");
}

#[test]
fn inverted_limits() {
    let text = edit("<joint name=\"l_knee\"", "lower=\"0.0\" upper=\"2.3\"", "lower=\"2.3\" upper=\"0.0\"");
    let msg = message(&text);
    assert!(msg.contains("`l_knee` has limits lower 2.3 > upper 0"), "{msg}");
    let text = edit("<joint name=\"l_knee\"", "velocity=\"8.0\"", "velocity=\"0\"");
    let msg = message(&text);
    assert!(msg.contains("`l_knee` has velocity limit 0"), "{msg}");
}

#[test]
fn bad_mass() {
    let text = edit("<link name=\"l_thigh\"", "<mass value=\"6.0\"/>", "<mass value=\"-1\"/>");
    let msg = message(&text);
    assert!(msg.contains("link `l_thigh` has mass -1 kg"), "{msg}");
    let text = edit("<link name=\"r_shank\"", "<mass value=\"3.5\"/>", "<mass value=\"0\"/>");
    let msg = message(&text);
    assert!(msg.contains("link `r_shank` has mass 0 kg"), "{msg}");
}

#[test]
fn hip_axes_do_not_intersect() {
    let text = edit("<joint name=\"l_hip_roll\"", "xyz=\"0 0 0\"", "xyz=\"0.02 0 0\"");
    let msg = message(&text);
    assert!(msg.contains("`l_hip_roll` is offset [0.02, 0.0, 0.0] m"), "{msg}");
    assert!(msg.contains("hip axes do not intersect"), "{msg}");
    let text = edit("<joint name=\"r_ankle_roll\"", "xyz=\"0 0 0\"", "xyz=\"0 0 -0.01\"");
    let msg = message(&text);
    assert!(msg.contains("ankle axes do not intersect"), "{msg}");
}

#[test]
fn other_geometry_errors() {
    let text = edit("<joint name=\"l_knee\"", "xyz=\"0 0 -0.38\"", "xyz=\"0.03 0 -0.38\"");
    assert!(message(&text).contains("straight below"));
    let text = edit("<joint name=\"l_knee\"", "rpy=\"0 0 0\"", "rpy=\"0 0.1 0\"");
    assert!(message(&text).contains("origin rpy"));
    let text = edit("<joint name=\"l_knee\"", "<parent link=\"l_thigh\"/>", "<parent link=\"pelvis\"/>");
    let msg = message(&text);
    assert!(msg.contains("`l_knee` has parent link `pelvis`, expected `l_thigh`"), "{msg}");
    let text = edit("<joint name=\"waist_pitch\"", "type=\"revolute\"", "type=\"prismatic\"");
    assert!(message(&text).contains("`waist_pitch` is prismatic, expected revolute"));
    let text = NOMINAL_URDF.replacen("<link name=\"r_fsr_rl\"/>", "", 1);
    let msg = message(&text);
    assert!(msg.contains("r_fsr_rl"), "{msg}");
    let text = edit("<joint name=\"l_sole_joint\"", "xyz=\"0 0 -0.1\"", "xyz=\"0 0 0.1\"");
    assert!(message(&text).contains("the sole must be below"));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// No input makes the loader panic: random cuts and byte changes of the nominal file.
    #[test]
    fn no_panic_on_mangled_input(cut in 0..NOMINAL_URDF.len(), pos in 0..NOMINAL_URDF.len(), byte in any::<u8>()) {
        let mut bytes = NOMINAL_URDF.as_bytes()[..cut.max(1)].to_vec();
        let p = pos % bytes.len();
        bytes[p] = byte;
        let text = String::from_utf8_lossy(&bytes);
        let _ = load(&text);
        let mut whole = NOMINAL_URDF.as_bytes().to_vec();
        whole[pos] = byte;
        let _ = load(&String::from_utf8_lossy(&whole));
    }

    #[test]
    fn no_panic_on_numbers(value in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1e308), any::<f64>()]) {
        for (start, from) in [
            ("<joint name=\"l_knee\"", "upper=\"2.3\""),
            ("<joint name=\"l_knee\"", "xyz=\"0 0 -0.38\""),
            ("<link name=\"trunk\"", "<mass value=\"40.0\"/>"),
        ] {
            let to = if from.starts_with("upper") {
                format!("upper=\"{value}\"")
            } else if from.starts_with("xyz") {
                format!("xyz=\"0 0 {value}\"")
            } else {
                format!("<mass value=\"{value}\"/>")
            };
            let _ = load(&edit(start, from, &to));
        }
    }
}
