//! The clock of every message's `t_ns`, and the conversions between its nanoseconds and
//! seconds. The cores never read it: time is read once in `main` and injected.

/// Nanoseconds on `CLOCK_MONOTONIC`: the clock of every message's `t_ns`. It is one clock for
/// every process of the host (time since boot, not counting suspend), so the `t_ns` of
/// different publishers compare; it never jumps with the wall clock.
#[must_use]
#[allow(unsafe_code)]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime only writes the timespec it is given a pointer to, which lives on
    // this stack frame; CLOCK_MONOTONIC exists on every Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    let secs = u64::try_from(ts.tv_sec).unwrap_or(0);
    let nanos = u64::try_from(ts.tv_nsec).unwrap_or(0);
    secs.saturating_mul(1_000_000_000).saturating_add(nanos)
}

/// Nanoseconds of a time in seconds, for a message's `t_ns` (negative and non-finite times
/// give 0).
#[must_use]
pub fn nanos(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 { (t_s * 1e9).round() as u64 } else { 0 }
}

/// Seconds of a message's `t_ns`.
#[must_use]
pub fn seconds(t_ns: u64) -> f64 {
    t_ns as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_ns_does_not_go_back() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0);
        assert!(b >= a);
    }
}
