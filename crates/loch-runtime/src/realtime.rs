//! The real-time set-up of a daemon: a `SCHED_FIFO` priority, a CPU affinity, locked memory
//! and the timer slack, each optional, and none of them ever fatal.
//!
//! [`apply`] asks the kernel for what [`RealtimeSettings`] name and reports, item by item,
//! what it got ([`RealtimeReport::applied`]) and what it was refused, with the reason and how
//! to grant it ([`RealtimeReport::warnings`]). A daemon logs the report and runs either way:
//! the simulator, CI and a developer's machine ask for nothing (the default), and a robot
//! whose unit lacks a capability still walks, only with worse timing.
//!
//! **Per thread or per process.** On Linux the scheduling policy and the CPU affinity belong to
//! a *thread*: `sched_setscheduler(0, ..)` and `sched_setaffinity(0, ..)` change the calling
//! thread only, and a new thread inherits both from the thread that starts it. Locked memory
//! (`mlockall`) covers the whole process. So `apply` is meant to run on the main thread,
//! first thing in `main` once the configuration is read and before any other thread starts:
//! then every thread of the daemon has the settings, and they are in effect per process.
//! Called on another thread it changes that thread (and the threads it starts) only, which
//! is what the tests use to leave the test runner's threads alone.
//!
//! The timer slack (`prctl(PR_SET_TIMERSLACK)`) is how much later than asked the kernel may
//! end a timed sleep of a thread on the normal scheduler, to group wake-ups: 50 µs unless set,
//! which a loop on a 1 ms period sees as its lateness. It needs no privilege; a `SCHED_FIFO`
//! thread has none anyway.
//!
//! Order: the affinity first, then the timer slack, then the memory lock (which faults in every mapped page and can
//! take a while: better not at a real-time priority), then the priority.

use std::fmt;

/// CPU indices go up to `MAX_CPUS - 1`: the size of the kernel interface's fixed CPU set
/// (glibc's `CPU_SETSIZE`).
pub const MAX_CPUS: usize = 1024;

/// The highest `SCHED_FIFO` priority on Linux (the lowest is 1).
pub const MAX_FIFO_PRIORITY: u8 = 99;

/// The longest timer slack a daemon may ask for (ns): a millisecond.
pub const MAX_TIMER_SLACK_NS: u64 = 1_000_000;

/// What one daemon asks for. The default asks for nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RealtimeSettings {
    /// `SCHED_FIFO` priority, 1..=[`MAX_FIFO_PRIORITY`]; 0 leaves the normal scheduler.
    pub fifo_priority: u8,
    /// The CPUs the daemon may run on, each below [`MAX_CPUS`]; empty: all CPUs.
    pub cpus: Vec<usize>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page of the daemon is ever swapped out or
    /// faulted in late.
    pub lock_memory: bool,
    /// The timer slack (ns), 1..=[`MAX_TIMER_SLACK_NS`]; 0 leaves the kernel's (50 µs on the
    /// normal scheduler).
    pub timer_slack_ns: u64,
}

impl RealtimeSettings {
    /// Whether nothing is asked for.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.requested().is_empty()
    }

    /// The items asked for, in the order [`apply`] applies them.
    #[must_use]
    pub fn requested(&self) -> Vec<RealtimeItem> {
        let mut items = Vec::new();
        if !self.cpus.is_empty() {
            items.push(RealtimeItem::Affinity);
        }
        if self.timer_slack_ns != 0 {
            items.push(RealtimeItem::TimerSlack);
        }
        if self.lock_memory {
            items.push(RealtimeItem::LockMemory);
        }
        if self.fifo_priority != 0 {
            items.push(RealtimeItem::FifoPriority);
        }
        items
    }
}

/// One thing [`apply`] can be asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RealtimeItem {
    /// The CPU affinity.
    Affinity,
    /// The timer slack.
    TimerSlack,
    /// Locked memory.
    LockMemory,
    /// The `SCHED_FIFO` priority.
    FifoPriority,
}

/// Something [`apply`] was granted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Applied {
    /// Which item.
    pub item: RealtimeItem,
    /// What is now in effect, e.g. `SCHED_FIFO priority 50`.
    pub what: String,
}

impl fmt::Display for Applied {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.what)
    }
}

/// Something [`apply`] was refused: what was asked, what the kernel said and how to grant it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RealtimeWarning {
    /// Which item.
    pub item: RealtimeItem,
    /// What was asked, e.g. `SCHED_FIFO priority 50`.
    pub asked: String,
    /// The errno (`EPERM`, `EINVAL`, `ENOMEM`, ...).
    pub errno: i32,
    /// The errno's text, e.g. `Operation not permitted (os error 1)`.
    pub reason: String,
    /// How to grant it.
    pub remedy: String,
}

impl fmt::Display for RealtimeWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} not applied: {}; {}", self.asked, self.reason, self.remedy)
    }
}

/// What [`apply`] did: each item asked for is in exactly one of the two lists.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RealtimeReport {
    /// Granted, in the order applied.
    pub applied: Vec<Applied>,
    /// Refused, with the reasons.
    pub warnings: Vec<RealtimeWarning>,
}

impl RealtimeReport {
    /// Whether the item was granted.
    #[must_use]
    pub fn was_applied(&self, item: RealtimeItem) -> bool {
        self.applied.iter().any(|a| a.item == item)
    }
}

/// Applies `settings` to the calling thread (policy, affinity; threads started later inherit
/// them) and the process (locked memory). Never fails: what the kernel refuses is a warning in
/// the report, and the daemon runs on with the normal scheduler, all CPUs or unlocked memory.
/// Nothing is done for items not asked for.
#[must_use]
pub fn apply(settings: &RealtimeSettings) -> RealtimeReport {
    let mut report = RealtimeReport::default();
    for item in settings.requested() {
        let result = match item {
            RealtimeItem::Affinity => set_affinity(&settings.cpus),
            RealtimeItem::TimerSlack => set_timer_slack(settings.timer_slack_ns),
            RealtimeItem::LockMemory => lock_memory(),
            RealtimeItem::FifoPriority => set_fifo_priority(settings.fifo_priority),
        };
        match result {
            Ok(what) => report.applied.push(Applied { item, what }),
            Err(w) => report.warnings.push(w),
        }
    }
    report
}

fn cpu_list(cpus: &[usize]) -> String {
    cpus.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
}

fn last_errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

fn errno_text(errno: i32) -> String {
    std::io::Error::from_raw_os_error(errno).to_string()
}

/// The soft limit of `resource`, as text ("unlimited" or the number).
#[allow(unsafe_code)]
fn soft_limit(resource: libc::__rlimit_resource_t) -> String {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes only the rlimit it is given a pointer to, on this stack frame.
    let rc = unsafe { libc::getrlimit(resource, &mut lim) };
    if rc != 0 {
        "unknown".to_string()
    } else if lim.rlim_cur == libc::RLIM_INFINITY {
        "unlimited".to_string()
    } else {
        lim.rlim_cur.to_string()
    }
}

/// The warning for a refused item: the errno's text and how to grant the item.
#[must_use]
pub fn warning(item: RealtimeItem, asked: String, errno: i32) -> RealtimeWarning {
    let remedy = match (item, errno) {
        (RealtimeItem::FifoPriority, libc::EPERM) => format!(
            "a real-time priority needs CAP_SYS_NICE or an RLIMIT_RTPRIO at least as high \
             (now {}): the systemd units grant it with AmbientCapabilities=CAP_SYS_NICE and \
             LimitRTPRIO=90; by hand, `setcap cap_sys_nice+ep` on the binary or `ulimit -r`; \
             under cgroup v1 the daemon's cgroup also needs a real-time budget \
             (cpu.rt_runtime_us)",
            soft_limit(libc::RLIMIT_RTPRIO)
        ),
        (RealtimeItem::FifoPriority, _) => {
            format!("SCHED_FIFO priorities are 1..={MAX_FIFO_PRIORITY}; running on the normal scheduler")
        }
        (RealtimeItem::Affinity, libc::EINVAL) => format!(
            "none of these CPUs is online and allowed for this process ({} CPUs online; a \
             cpuset cgroup, systemd's AllowedCPUs= or a container can narrow the set; CPU \
             indices are below {MAX_CPUS}): running on all allowed CPUs",
            online_cpus()
        ),
        (RealtimeItem::Affinity, _) => "running on all allowed CPUs".to_string(),
        (RealtimeItem::TimerSlack, _) => format!(
            "a timer slack is 1..={MAX_TIMER_SLACK_NS} ns; keeping the kernel's (50 µs on the \
             normal scheduler)"
        ),
        (RealtimeItem::LockMemory, _) => format!(
            "locking the memory needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK above the daemon's \
             size (now {} bytes): the systemd units grant it with \
             AmbientCapabilities=CAP_IPC_LOCK and LimitMEMLOCK=infinity; by hand, `ulimit -l \
             unlimited`; running with pageable memory",
            soft_limit(libc::RLIMIT_MEMLOCK)
        ),
    };
    RealtimeWarning { item, asked, errno, reason: errno_text(errno), remedy }
}

fn online_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

#[allow(unsafe_code)]
fn set_affinity(cpus: &[usize]) -> Result<String, RealtimeWarning> {
    let asked = format!("CPU affinity {}", cpu_list(cpus));
    if cpus.iter().any(|&c| c >= MAX_CPUS) {
        return Err(warning(RealtimeItem::Affinity, asked, libc::EINVAL));
    }
    // SAFETY: cpu_set_t is a plain bit array, valid when zeroed.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in cpus {
        // SAFETY: `cpu` < MAX_CPUS = CPU_SETSIZE, the number of bits of `set` (checked above).
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    // SAFETY: the kernel reads `size_of::<cpu_set_t>()` bytes of `set`, which lives here.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc != 0 {
        return Err(warning(RealtimeItem::Affinity, asked, last_errno()));
    }
    Ok(asked)
}

#[allow(unsafe_code)]
fn set_timer_slack(ns: u64) -> Result<String, RealtimeWarning> {
    let asked = format!("timer slack {ns} ns");
    let Some(slack) =
        (1..=MAX_TIMER_SLACK_NS).contains(&ns).then(|| libc::c_ulong::try_from(ns).ok()).flatten()
    else {
        return Err(warning(RealtimeItem::TimerSlack, asked, libc::EINVAL));
    };
    // SAFETY: PR_SET_TIMERSLACK takes a number and touches no memory of ours.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, slack, 0, 0, 0) };
    if rc != 0 {
        return Err(warning(RealtimeItem::TimerSlack, asked, last_errno()));
    }
    Ok(asked)
}

/// The calling thread's timer slack (ns), `None` if the call fails.
#[must_use]
#[allow(unsafe_code)]
pub fn current_timer_slack_ns() -> Option<u64> {
    // SAFETY: PR_GET_TIMERSLACK takes no pointer; it returns the slack.
    let rc = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    u64::try_from(rc).ok()
}

#[allow(unsafe_code)]
fn lock_memory() -> Result<String, RealtimeWarning> {
    let asked = "locked memory (mlockall MCL_CURRENT|MCL_FUTURE)".to_string();
    // SAFETY: mlockall takes only flags and touches no memory of ours.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc != 0 {
        return Err(warning(RealtimeItem::LockMemory, asked, last_errno()));
    }
    Ok(asked)
}

#[allow(unsafe_code)]
fn set_fifo_priority(priority: u8) -> Result<String, RealtimeWarning> {
    let asked = format!("SCHED_FIFO priority {priority}");
    if !(1..=MAX_FIFO_PRIORITY).contains(&priority) {
        return Err(warning(RealtimeItem::FifoPriority, asked, libc::EINVAL));
    }
    let param = libc::sched_param { sched_priority: i32::from(priority) };
    // SAFETY: the kernel reads the sched_param, which lives on this stack frame.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc != 0 {
        return Err(warning(RealtimeItem::FifoPriority, asked, last_errno()));
    }
    Ok(asked)
}

/// The CPUs the calling thread may run on (`sched_getaffinity`), `None` if the call fails.
#[must_use]
#[allow(unsafe_code)]
pub fn current_affinity() -> Option<Vec<usize>> {
    // SAFETY: cpu_set_t is a plain bit array, valid when zeroed.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: the kernel writes at most `size_of::<cpu_set_t>()` bytes into `set`.
    let rc = unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return None;
    }
    // SAFETY: every index is below CPU_SETSIZE, the number of bits of `set`.
    Some((0..MAX_CPUS).filter(|&c| unsafe { libc::CPU_ISSET(c, &set) }).collect())
}

/// Moves the calling thread to `SCHED_IDLE` (the threads it starts afterwards inherit it): it
/// runs only when no other thread wants the CPU. For a helper process beside the daemons (the
/// live view), which must never delay them. Needs no privilege.
///
/// # Errors
/// The `errno` of `sched_setscheduler`.
#[allow(unsafe_code)]
pub fn run_when_idle() -> Result<(), i32> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler reads the sched_param on this stack frame; 0 is the calling
    // thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) };
    if rc != 0 { Err(last_errno()) } else { Ok(()) }
}

/// The calling thread's `SCHED_FIFO` priority, `None` when it runs on another policy.
#[must_use]
#[allow(unsafe_code)]
pub fn current_fifo_priority() -> Option<u8> {
    // SAFETY: sched_getscheduler takes a thread id (0: the calling one) and touches no memory.
    if unsafe { libc::sched_getscheduler(0) } != libc::SCHED_FIFO {
        return None;
    }
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: the kernel writes the sched_param, which lives on this stack frame.
    if unsafe { libc::sched_getparam(0, &mut param) } != 0 {
        return None;
    }
    u8::try_from(param.sched_priority).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(unsafe_code)]
    fn a_thread_can_step_back_to_idle_and_its_threads_inherit_it() {
        let policies = on_own_thread(|| {
            run_when_idle().expect("no privilege needed");
            // SAFETY: sched_getscheduler takes a thread id (0: the calling one).
            let own = unsafe { libc::sched_getscheduler(0) };
            let child = std::thread::spawn(|| unsafe { libc::sched_getscheduler(0) }).join().expect("joins");
            (own, child)
        });
        assert_eq!(policies, (libc::SCHED_IDLE, libc::SCHED_IDLE));
    }

    /// Runs `f` on a thread of its own, so that policy and affinity changes stay there.
    fn on_own_thread<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        std::thread::spawn(f).join().expect("the thread ran to its end")
    }

    /// Each requested item is in exactly one of the lists, and nothing else is.
    fn assert_accounted(settings: &RealtimeSettings, report: &RealtimeReport) {
        for item in settings.requested() {
            let applied = report.applied.iter().filter(|a| a.item == item).count();
            let warned = report.warnings.iter().filter(|w| w.item == item).count();
            assert_eq!(applied + warned, 1, "{item:?} in applied {applied}x, warnings {warned}x: {report:?}");
        }
        assert_eq!(report.applied.len() + report.warnings.len(), settings.requested().len(), "{report:?}");
    }

    #[test]
    fn nothing_asked_nothing_done() {
        let settings = RealtimeSettings::default();
        assert!(settings.is_empty());
        let (report, affinity_before, affinity_after) = on_own_thread(move || {
            let before = current_affinity();
            let r = apply(&settings);
            (r, before, current_affinity())
        });
        assert_eq!(report, RealtimeReport::default());
        assert_eq!(affinity_before, affinity_after);
    }

    #[test]
    fn priority_50_applies_or_warns() {
        let settings = RealtimeSettings { fifo_priority: 50, ..RealtimeSettings::default() };
        let s = settings.clone();
        let (report, now) = on_own_thread(move || {
            let r = apply(&s);
            (r, current_fifo_priority())
        });
        assert_accounted(&settings, &report);
        if report.was_applied(RealtimeItem::FifoPriority) {
            assert_eq!(now, Some(50), "applied, so the thread runs at SCHED_FIFO 50");
            assert_eq!(report.applied[0].to_string(), "SCHED_FIFO priority 50");
        } else {
            assert_eq!(now, None, "refused, so the thread stays on the normal scheduler");
            let w = &report.warnings[0];
            let text = w.to_string();
            assert!(text.starts_with("SCHED_FIFO priority 50 not applied: "), "{text}");
            assert!(text.contains(&errno_text(w.errno)), "{text}");
        }
    }

    #[test]
    fn affinity_to_cpu_0_applies() {
        let settings = RealtimeSettings { cpus: vec![0], ..RealtimeSettings::default() };
        let s = settings.clone();
        let (report, now) = on_own_thread(move || {
            let r = apply(&s);
            (r, current_affinity())
        });
        assert_accounted(&settings, &report);
        assert!(report.warnings.is_empty(), "{report:?}");
        assert_eq!(report.applied[0].to_string(), "CPU affinity 0");
        assert_eq!(now, Some(vec![0]), "sched_getaffinity after apply");
    }

    #[test]
    fn affinity_to_cpus_that_do_not_exist_warns_and_changes_nothing() {
        // CPU 1023 exists on no machine this runs on; 1024 is beyond the kernel interface.
        for cpus in [vec![MAX_CPUS - 1], vec![MAX_CPUS]] {
            if std::thread::available_parallelism().map_or(1, usize::from) >= MAX_CPUS {
                return;
            }
            let settings = RealtimeSettings { cpus: cpus.clone(), ..RealtimeSettings::default() };
            let s = settings.clone();
            let (report, before, after) = on_own_thread(move || {
                let before = current_affinity();
                let r = apply(&s);
                (r, before, current_affinity())
            });
            assert_accounted(&settings, &report);
            let w = &report.warnings[0];
            assert_eq!(w.errno, libc::EINVAL, "{w}");
            let text = w.to_string();
            assert!(text.starts_with(&format!("CPU affinity {} not applied: ", cpus[0])), "{text}");
            assert!(text.contains("running on all allowed CPUs"), "{text}");
            assert_eq!(before, after, "a refused affinity leaves the thread's CPUs as they were");
        }
    }

    #[test]
    fn a_timer_slack_of_1_ns_applies_and_threads_inherit_it() {
        let settings = RealtimeSettings { timer_slack_ns: 1, ..RealtimeSettings::default() };
        let s = settings.clone();
        let (report, before, now, child) = on_own_thread(move || {
            let before = current_timer_slack_ns();
            let r = apply(&s);
            let child = std::thread::spawn(current_timer_slack_ns).join().expect("joins");
            (r, before, current_timer_slack_ns(), child)
        });
        assert_accounted(&settings, &report);
        assert_eq!(report.applied[0].to_string(), "timer slack 1 ns");
        assert_ne!(before, Some(1), "a new thread has the kernel's slack");
        assert_eq!((now, child), (Some(1), Some(1)));
        // Out of range: refused without a call, the thread's slack unchanged.
        for ns in [MAX_TIMER_SLACK_NS + 1, u64::MAX] {
            let settings = RealtimeSettings { timer_slack_ns: ns, ..RealtimeSettings::default() };
            let s = settings.clone();
            let (report, before, after) = on_own_thread(move || {
                let before = current_timer_slack_ns();
                let r = apply(&s);
                (r, before, current_timer_slack_ns())
            });
            assert_accounted(&settings, &report);
            assert_eq!(report.warnings[0].errno, libc::EINVAL);
            assert!(report.warnings[0].to_string().contains("1..=1000000 ns"), "{}", report.warnings[0]);
            assert_eq!(before, after);
        }
    }

    #[test]
    fn out_of_range_priority_warns_without_a_system_call() {
        let settings = RealtimeSettings { fifo_priority: 100, ..RealtimeSettings::default() };
        let report = apply(&settings);
        assert_accounted(&settings, &report);
        assert_eq!(report.warnings[0].errno, libc::EINVAL);
        assert!(report.warnings[0].to_string().contains("1..=99"), "{}", report.warnings[0]);
    }

    #[test]
    fn permission_warnings_say_how_to_grant() {
        let w = warning(RealtimeItem::FifoPriority, "SCHED_FIFO priority 50".into(), libc::EPERM);
        let text = w.to_string();
        for part in [
            "SCHED_FIFO priority 50 not applied: Operation not permitted",
            "CAP_SYS_NICE",
            "RLIMIT_RTPRIO",
            "LimitRTPRIO",
        ] {
            assert!(text.contains(part), "{part}: {text}");
        }
        let w = warning(RealtimeItem::LockMemory, "locked memory".into(), libc::ENOMEM);
        let text = w.to_string();
        for part in ["locked memory not applied: Cannot allocate memory", "CAP_IPC_LOCK", "LimitMEMLOCK"] {
            assert!(text.contains(part), "{part}: {text}");
        }
    }
}
