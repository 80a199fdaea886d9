//! Leg kinematics timing: IK of one leg (target at most 1 µs), FK of both legs plus the
//! centre of mass (target at most 2 µs). Run with `cargo bench --bench kinematics`; the
//! allocation columns must read 0.

use divan::{Bencher, black_box};
use loch_model::{JointVector, Side, leg_offset, nominal};

#[global_allocator]
static ALLOC: divan::AllocProfiler = divan::AllocProfiler::system();

fn main() {
    divan::main();
}

fn walking_posture() -> JointVector {
    let mut q = JointVector::zeros();
    for side in Side::BOTH {
        let o = leg_offset(side);
        q[o + 1] = 0.03 * side.sign();
        q[o + 2] = -0.45;
        q[o + 3] = 0.9;
        q[o + 4] = -0.45;
    }
    q
}

#[divan::bench]
fn leg_ik(b: Bencher) {
    let model = nominal().expect("nominal model");
    let pose = model.feet_fk(&walking_posture()).pv_from_lf;
    b.bench_local(|| model.leg_ik(Side::Left, black_box(&pose)));
}

#[divan::bench]
fn leg_ik_clamped(b: Bencher) {
    let model = nominal().expect("nominal model");
    let pose = model.feet_fk(&walking_posture()).pv_from_lf;
    b.bench_local(|| model.leg_ik_clamped(Side::Left, black_box(&pose)));
}

#[divan::bench]
fn fk_both_legs_and_com(b: Bencher) {
    let model = nominal().expect("nominal model");
    let q = walking_posture();
    b.bench_local(|| model.body_fk(black_box(&q)));
}

#[divan::bench]
fn com_from_ik_trig(b: Bencher) {
    let model = nominal().expect("nominal model");
    let feet = model.feet_fk(&walking_posture());
    let trig = [
        model.leg_ik_trig(Side::Left, &feet.pv_from_lf).expect("ik").1,
        model.leg_ik_trig(Side::Right, &feet.pv_from_rf).expect("ik").1,
    ];
    b.bench_local(|| model.com_pv_from_trig(black_box(&trig), [0.0, 0.0]));
}
