//! `[realtime]`: `SCHED_FIFO` priority, locked memory and CPU pinning for the loop thread.
//!
//! [`apply`] is called by the loop thread once, after the logger thread started (threads
//! inherit the policy when they are created, so the logger keeps the normal scheduler and its
//! disk writes never compete with the loop). Each setting is tried on its own; what the OS
//! refuses is a [`Warning`] with the OS's reason (`Operation not permitted (os error 1)`), and
//! with `required = true` an error.

use serde::Serialize;

use crate::config::RealtimeSection;

/// What [`apply`] did: the report's `realtime` field.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct RealtimeReport {
    /// The `SCHED_FIFO` priority asked for (`None`: not asked).
    pub priority: Option<i64>,
    /// Whether locked memory was asked for.
    pub lock_memory: bool,
    /// The CPU asked for (`None`: not pinned).
    pub cpu: Option<i64>,
    /// The priority was applied.
    pub priority_applied: bool,
    /// The memory was locked.
    pub lock_memory_applied: bool,
    /// The thread was pinned.
    pub cpu_applied: bool,
    /// What the OS refused, with its reason.
    pub warnings: Vec<String>,
}

/// A setting the OS refused and `required = true`.
#[derive(Debug, thiserror::Error)]
#[error("[realtime] required = true and the OS refused: {}", .0.join("; "))]
pub struct RealtimeError(pub Vec<String>);

/// Apply `settings` to the calling thread (and, for `lock_memory`, the process); returns what
/// was applied and what was refused.
///
/// # Errors
/// [`RealtimeError`] when a setting was refused and `settings.required`.
pub fn apply(settings: &RealtimeSection) -> Result<RealtimeReport, RealtimeError> {
    let mut r = RealtimeReport {
        priority: settings.priority,
        lock_memory: settings.lock_memory,
        cpu: settings.cpu,
        ..RealtimeReport::default()
    };
    if settings.lock_memory {
        match lock_memory() {
            Ok(()) => r.lock_memory_applied = true,
            Err(e) => r.warnings.push(format!("lock_memory: mlockall(MCL_CURRENT | MCL_FUTURE): {e}")),
        }
    }
    if let Some(cpu) = settings.cpu {
        match pin_to_cpu(cpu) {
            Ok(()) => r.cpu_applied = true,
            Err(e) => r.warnings.push(format!("cpu = {cpu}: sched_setaffinity: {e}")),
        }
    }
    if let Some(p) = settings.priority {
        match set_fifo_priority(p) {
            Ok(()) => r.priority_applied = true,
            Err(e) => r.warnings.push(format!("priority = {p}: sched_setscheduler(SCHED_FIFO): {e}")),
        }
    }
    if settings.required && !r.warnings.is_empty() {
        return Err(RealtimeError(r.warnings));
    }
    Ok(r)
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
/// Try `settings` on a short-lived probe thread, before anything is written: with
/// `required = true` a refusal is the error [`apply`] would give later; otherwise nothing. (The
/// loop applies the settings for real after its logger thread started; `mlockall` from the
/// probe already holds for the whole process, as the loop's would.)
///
/// # Errors
/// [`RealtimeError`] when `required` and the OS refuses a setting.
pub fn probe(settings: &RealtimeSection) -> Result<(), RealtimeError> {
    if !settings.required {
        return Ok(());
    }
    let s = *settings;
    match std::thread::Builder::new().name("kfc-rt-probe".into()).spawn(move || apply(&s).map(|_| ())) {
        Ok(handle) => handle.join().unwrap_or_else(|_| Err(RealtimeError(vec!["probe thread failed".into()]))),
        Err(e) => Err(RealtimeError(vec![format!("probe thread: {e}")])),
    }
}

#[allow(unsafe_code)]
fn lock_memory() -> std::io::Result<()> {
    // SAFETY: mlockall takes flags only, touches no memory of ours and has no preconditions.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
}

/// `SCHED_FIFO` at `priority` for the calling thread (`pthread_setschedparam` on itself).
#[allow(unsafe_code)]
fn set_fifo_priority(priority: i64) -> std::io::Result<()> {
    let priority = i32::try_from(priority).map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: `param` is a valid, initialised sched_param that outlives the call, and
    // pthread_self() is always a valid handle of the calling thread.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    // pthread functions return the error number instead of setting errno.
    if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc)) }
}

/// Pin the calling thread to `cpu` (`sched_setaffinity`, through rustix: no unsafe).
fn pin_to_cpu(cpu: i64) -> std::io::Result<()> {
    let cpu = usize::try_from(cpu).map_err(|_| std::io::Error::from(std::io::ErrorKind::InvalidInput))?;
    if cpu >= rustix::thread::CpuSet::MAX_CPU {
        return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
    }
    let mut set = rustix::thread::CpuSet::new();
    set.set(cpu);
    rustix::thread::sched_setaffinity(None, &set).map_err(std::io::Error::from)
}

/// The calling thread's scheduling policy and priority (`SCHED_OTHER` is 0), for tests and the
/// start-up line.
#[allow(unsafe_code)]
pub fn current_policy() -> (i32, i32) {
    let mut policy = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: both out-pointers point to live, writable locals of the right types.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc == 0 { (policy, param.sched_priority) } else { (-1, -1) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_setting_is_a_warning_with_the_os_reason_or_an_error_when_required() {
        // CPU 1000 does not exist here: the OS refuses with EINVAL.
        let s = RealtimeSection { cpu: Some(1000), ..RealtimeSection::default() };
        let r = std::thread::spawn(move || apply(&s)).join().unwrap().unwrap();
        assert!(!r.cpu_applied);
        assert!(r.warnings[0].contains("cpu = 1000") && r.warnings[0].contains("os error 22"), "{:?}", r.warnings);
        let s = RealtimeSection { cpu: Some(1000), required: true, ..RealtimeSection::default() };
        let e = std::thread::spawn(move || apply(&s)).join().unwrap().unwrap_err();
        assert!(e.to_string().contains("os error 22"), "{e}");
    }

    #[test]
    fn fifo_and_pinning_apply_to_the_calling_thread_where_permitted() {
        let s = RealtimeSection { priority: Some(10), cpu: Some(0), ..RealtimeSection::default() };
        let (r, policy) = std::thread::spawn(move || (apply(&s).unwrap(), current_policy())).join().unwrap();
        if r.priority_applied {
            assert_eq!(policy, (libc::SCHED_FIFO, 10));
        } else {
            eprintln!("SCHED_FIFO refused here: {:?}", r.warnings);
        }
        assert!(r.cpu_applied, "{:?}", r.warnings);
        // The test thread itself kept the normal scheduler.
        assert_eq!(current_policy().0, libc::SCHED_OTHER);
    }
}
