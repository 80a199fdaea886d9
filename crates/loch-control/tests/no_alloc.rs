//! The control tick allocates nothing: a counting global allocator over 10 000 ticks of
//! walking, with every controller on and the landings ended by contact. Only the allocations
//! of the thread that runs the ticks count (the controller starts no thread): the test
//! harness's own thread may allocate meanwhile, printing the test's name.

mod common;

use common::Plant;
use loch_control::{ControlConfig, ControlState, Controller, LandingConfig};
use loch_gait::{PhaseKind, PlannerConfig, WalkParams};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Whether this thread's allocations count (a const initialiser: reading it never
    /// allocates).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator and only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// A controller of the configured defaults, standing at 0 s.
fn configured(model: &loch_model::RobotModel, params: WalkParams, dt: f64) -> Controller {
    let (control, landing, planner) =
        (ControlConfig::default(), LandingConfig::default(), PlannerConfig::default());
    Controller::new(model.clone(), control, landing, planner, params, dt, 0.0).expect("controller")
}

#[test]
fn ten_thousand_ticks_of_walking_allocate_nothing() {
    let dt = 0.005;
    let model = loch_model::nominal().expect("model");
    let params = WalkParams { step_length_m: 0.2, ..WalkParams::default() };
    let mut c = configured(&model, params, dt);
    let mut plant = Plant::new(model, *c.last_command(), params.step_width_m);
    c.walk(0.0, None, None).expect("walk");
    COUNTED.with(|c| c.set(true));
    let mut during_ticks = 0;
    let mut landings = 0;
    let mut last_steps = 0;
    for k in 0..10_000u64 {
        let t = k as f64 * dt;
        let dsp = c.status().phase.kind() == PhaseKind::Dsp;
        let (s, j) = plant.sense(t, dt, dsp);
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let out = c.tick(t, &s, &j);
        during_ticks += ALLOCATIONS.load(Ordering::Relaxed) - before;
        plant.apply(&out);
        assert_eq!(out.status.state, ControlState::Walking, "at tick {k}: {:?}", out.status.fault);
        if out.status.steps_done != last_steps {
            landings += 1;
            last_steps = out.status.steps_done;
        }
    }
    assert!(landings >= 25, "walked {landings} steps");
    assert_eq!(during_ticks, 0, "the control tick allocated");
}

/// The checks before a walk and before a change of parameters (the cart-table evaluation of
/// the next swings) run on buffers the controller sized at start-up: a walk taken, a change
/// taken and a change refused allocate nothing either.
#[test]
fn checking_walks_and_changes_allocates_nothing() {
    let dt = 0.005;
    let model = loch_model::nominal().expect("model");
    let params = WalkParams::default();
    let mut c = configured(&model, params, dt);
    let mut plant = Plant::new(model, *c.last_command(), params.step_width_m);
    let hurried = WalkParams { step_length_m: 0.29, ssp_s: 0.5, dsp_s: 0.1, ..params };
    COUNTED.with(|c| c.set(true));
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(c.walk(0.0, Some(4), Some(hurried)).is_err(), "unstable");
    c.walk(0.0, None, None).expect("walk");
    let mut changes = 0;
    for k in 0..1000u64 {
        let t = k as f64 * dt;
        let dsp = c.status().phase.kind() == PhaseKind::Dsp;
        let (s, j) = plant.sense(t, dt, dsp);
        let out = c.tick(t, &s, &j);
        plant.apply(&out);
        if k % 250 == 100 {
            assert!(c.set_params(t, hurried).is_err(), "unstable change");
            c.set_params(t, WalkParams { step_length_m: 0.15, ..params }).expect("stable change");
            changes += 1;
        }
    }
    let allocated = ALLOCATIONS.load(Ordering::Relaxed) - before;
    COUNTED.with(|c| c.set(false));
    assert_eq!(changes, 4);
    assert_eq!(allocated, 0, "the checks allocated");
}
