//! Publish-to-receive latency of LOCH messages through iceoryx2 shared memory, against the same
//! exchange over a UNIX datagram socket pair.
//!
//! Ping-pong between the main thread and an echo thread, each with its own node (as two
//! daemons would be), both receivers polling (busy-spinning on the non-blocking reads the
//! daemons use): the main thread publishes, the echo thread takes the sample with
//! `try_latest` and publishes it back, the main thread spins until it returns. One-way latency
//! is half the round trip. The wrappers validate every message on send and on receive, so the
//! figures include four `validate` calls per round trip. The UNIX socket runs the same
//! exchange with a buffer of the message's size, once polling (non-blocking `recv` in a spin)
//! and once blocking (the receiving thread sleeps in `recv` and the kernel wakes it).
//!
//! Run with `cargo bench --bench ipc` (a `harness = false` main: prints median and p99).
//! `LOCH_BENCH_ROUNDS` sets the measured round trips (default 20 000, after 2 000 warm-up).
//! Spinning threads want both cores: run it on an otherwise idle machine.

use std::io::ErrorKind;
use std::os::unix::net::UnixDatagram;
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use loch_model::JOINT_COUNT;
use loch_msg::{
    IpcConfig, IsolatedIpc, JointCommand, Message, SensorFrame, SensorSource, open_node, sensor_flags,
};

/// Warm-up round trips (not measured).
const WARMUP: usize = 2_000;
/// Measured round trips unless `LOCH_BENCH_ROUNDS` says otherwise.
const DEFAULT_ROUNDS: usize = 20_000;
/// Measured round trips of the blocking socket (each costs a wake-up).
const BLOCKING_ROUNDS: usize = 2_000;
/// A round trip that takes longer than this ends the bench (a lost message, not a slow one).
const ROUND_TIMEOUT: Duration = Duration::from_secs(2);
/// The echo thread gives up after this, whatever happens.
const ECHO_DEADLINE: Duration = Duration::from_secs(300);
/// `seq` of the message that tells the echo thread to stop.
const STOP: u64 = u64::MAX;

/// Median and 99th percentile of one-way latencies (half round trips).
#[derive(Debug, Clone, Copy)]
struct Figures {
    median_us: f64,
    p99_us: f64,
    rounds: usize,
}

fn figures(mut rtt_ns: Vec<u64>) -> Figures {
    rtt_ns.sort_unstable();
    let n = rtt_ns.len();
    let at = |q: usize| rtt_ns.get((n * q / 100).min(n.saturating_sub(1))).copied().unwrap_or(0);
    Figures { median_us: at(50) as f64 / 2_000.0, p99_us: at(99) as f64 / 2_000.0, rounds: n }
}

fn sensor_frame() -> SensorFrame {
    SensorFrame {
        ft_left_lf: [1.0, -2.0, -400.0, 0.5, -0.25, 0.0],
        ft_right_rf: [0.0, 0.0, -380.0, 0.0, 0.0, 0.1],
        sole_left_n: [100.0; 4],
        sole_right_n: [95.0; 4],
        gyro_rpy_w_rad: [0.01, -0.02, 1.5],
        gyro_rate_rad_s: [0.0, 0.1, -0.2],
        source: SensorSource::Sim.code(),
        flags: sensor_flags::ALL_VALID,
        ..SensorFrame::default()
    }
}

fn joint_command() -> JointCommand {
    JointCommand { q_rad: [0.1; JOINT_COUNT], sensor_seq: 1, ..JointCommand::default() }
}

trait SetSeq {
    fn set_seq(&mut self, seq: u64);
}
impl SetSeq for SensorFrame {
    fn set_seq(&mut self, seq: u64) {
        self.seq = seq;
    }
}
impl SetSeq for JointCommand {
    fn set_seq(&mut self, seq: u64) {
        self.seq = seq;
    }
}

/// Ping-pong of `T` through iceoryx2 on services `<name>/ping` and `<name>/pong`.
fn iceoryx2_round_trips<T: Message + SetSeq>(cfg: &IpcConfig, name: &str, msg: T, rounds: usize) -> Figures {
    let ping = format!("bench/{name}/ping");
    let pong = format!("bench/{name}/pong");
    let ready = Arc::new(Barrier::new(2));

    let echo = {
        let (cfg, ping, pong, ready) = (cfg.clone(), ping.clone(), pong.clone(), Arc::clone(&ready));
        std::thread::spawn(move || {
            let node = open_node(&cfg, "bench-echo").expect("echo node");
            let mut sub = node.subscriber::<T>(&ping).expect("echo subscriber");
            let mut publ = node.publisher::<T>(&pong).expect("echo publisher");
            ready.wait();
            let start = Instant::now();
            let mut spins = 0u32;
            loop {
                match sub.try_latest() {
                    Ok(Some(m)) if m.seq() == STOP => return,
                    Ok(Some(m)) => {
                        publ.publish_copy(&m).expect("echo publish");
                    }
                    Ok(None) => {
                        spins = spins.wrapping_add(1);
                        if spins.is_multiple_of(4096) && start.elapsed() > ECHO_DEADLINE {
                            return;
                        }
                        std::hint::spin_loop();
                    }
                    Err(e) => panic!("echo receive: {e}"),
                }
            }
        })
    };

    let node = open_node(cfg, "bench-main").expect("main node");
    let mut publ = node.publisher::<T>(&ping).expect("main publisher");
    let mut sub = node.subscriber::<T>(&pong).expect("main subscriber");
    ready.wait();

    let mut msg = msg;
    let mut rtt = Vec::with_capacity(rounds);
    for i in 0..(WARMUP + rounds) as u64 {
        msg.set_seq(i);
        let t0 = Instant::now();
        publ.publish_copy(&msg).expect("publish");
        let mut spins = 0u32;
        loop {
            if let Some(m) = sub.try_latest().expect("receive")
                && m.seq() == i
            {
                break;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(4096) && t0.elapsed() > ROUND_TIMEOUT {
                panic!("round trip {i} of {name} timed out");
            }
            std::hint::spin_loop();
        }
        let dt = t0.elapsed();
        if i >= WARMUP as u64 {
            rtt.push(u64::try_from(dt.as_nanos()).unwrap_or(u64::MAX));
        }
    }
    msg.set_seq(STOP);
    publ.publish_copy(&msg).expect("stop");
    echo.join().expect("echo thread");
    figures(rtt)
}

/// Ping-pong of a `len`-byte datagram over a UNIX socket pair; `polling`: non-blocking
/// receive in a spin on both ends, else blocking receives.
fn socket_round_trips(len: usize, polling: bool, rounds: usize) -> Figures {
    let (main_end, echo_end) = UnixDatagram::pair().expect("socket pair");
    for s in [&main_end, &echo_end] {
        s.set_nonblocking(polling).expect("nonblocking");
        if !polling {
            s.set_read_timeout(Some(ROUND_TIMEOUT)).expect("timeout");
        }
    }
    let echo = std::thread::spawn(move || {
        let mut buf = vec![0u8; len];
        let start = Instant::now();
        let mut spins = 0u32;
        loop {
            match echo_end.recv(&mut buf) {
                Ok(n) => {
                    let seq =
                        u64::from_ne_bytes(buf.get(..8).and_then(|b| b.try_into().ok()).unwrap_or([0; 8]));
                    if seq == STOP {
                        return;
                    }
                    echo_end.send(buf.get(..n).unwrap_or(&buf)).expect("echo send");
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    spins = spins.wrapping_add(1);
                    if spins.is_multiple_of(4096) && start.elapsed() > ECHO_DEADLINE {
                        return;
                    }
                    std::hint::spin_loop();
                }
                Err(e) if e.kind() == ErrorKind::TimedOut => {
                    if start.elapsed() > ECHO_DEADLINE {
                        return;
                    }
                }
                Err(e) => panic!("echo recv: {e}"),
            }
        }
    });

    let mut out = vec![0x5au8; len];
    let mut back = vec![0u8; len];
    let mut rtt = Vec::with_capacity(rounds);
    for i in 0..(WARMUP.min(rounds) + rounds) as u64 {
        out[..8].copy_from_slice(&i.to_ne_bytes());
        let t0 = Instant::now();
        main_end.send(&out).expect("send");
        let mut spins = 0u32;
        loop {
            match main_end.recv(&mut back) {
                Ok(_) if back[..8] == out[..8] => break,
                Ok(_) => {}
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    spins = spins.wrapping_add(1);
                    if spins.is_multiple_of(4096) && t0.elapsed() > ROUND_TIMEOUT {
                        panic!("socket round trip {i} timed out");
                    }
                    std::hint::spin_loop();
                }
                Err(e) => panic!("recv: {e}"),
            }
        }
        let dt = t0.elapsed();
        if i >= WARMUP.min(rounds) as u64 {
            rtt.push(u64::try_from(dt.as_nanos()).unwrap_or(u64::MAX));
        }
    }
    out[..8].copy_from_slice(&STOP.to_ne_bytes());
    main_end.send(&out).expect("stop");
    echo.join().expect("echo thread");
    figures(rtt)
}

fn row(name: &str, bytes: usize, f: Figures, reference: Option<Figures>) {
    let ratio = reference
        .map(|r| format!("{:>8.1}x", f.median_us / r.median_us))
        .unwrap_or_else(|| "       -".into());
    println!("{name:<48} {bytes:>5} B {:>9.2} µs {:>9.2} µs {ratio} {:>8}", f.median_us, f.p99_us, f.rounds);
}

fn main() {
    let rounds =
        std::env::var("LOCH_BENCH_ROUNDS").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_ROUNDS);
    let cores = std::thread::available_parallelism().map(usize::from).unwrap_or(0);
    println!("one-way latency = round trip / 2; {rounds} round trips after {WARMUP} warm-up; {cores} cores");
    println!(
        "{:<48} {:>7} {:>12} {:>12} {:>9} {:>8}",
        "exchange", "payload", "median", "p99", "vs iox2", "rounds"
    );

    let ipc = IsolatedIpc::new("bench_ipc");
    let sensor_size = size_of::<SensorFrame>();
    let command_size = size_of::<JointCommand>();

    let iox_sensor = iceoryx2_round_trips(&ipc, "sensor", sensor_frame(), rounds);
    row("iceoryx2 SensorFrame, polling", sensor_size, iox_sensor, None);
    let iox_command = iceoryx2_round_trips(&ipc, "command", joint_command(), rounds);
    row("iceoryx2 JointCommand, polling", command_size, iox_command, None);

    let uds_sensor = socket_round_trips(sensor_size, true, rounds);
    row("unix datagram SensorFrame-size, polling", sensor_size, uds_sensor, Some(iox_sensor));
    let uds_command = socket_round_trips(command_size, true, rounds);
    row("unix datagram JointCommand-size, polling", command_size, uds_command, Some(iox_command));
    let uds_blocking = socket_round_trips(sensor_size, false, BLOCKING_ROUNDS.min(rounds));
    row("unix datagram SensorFrame-size, blocking recv", sensor_size, uds_blocking, Some(iox_sensor));

    let target_us = 5.0;
    for (name, f) in [("SensorFrame", iox_sensor), ("JointCommand", iox_command)] {
        let verdict = if f.median_us <= target_us { "meets" } else { "MISSES" };
        println!("iceoryx2 {name}: median {:.2} µs {verdict} the target of {target_us} µs", f.median_us);
    }
}
