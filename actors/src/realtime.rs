//! Real-time scheduling for the live path's threads: asked of the OS, never assumed.
//!
//! A live round must not wait behind a recorder's compaction or an emulator that happens
//! to hold the core (on two cores they always do). A thread under `SCHED_FIFO` runs as
//! soon as it is woken and keeps its core until it blocks again, so the live path takes a
//! core when a round comes and gives it back when the mesh is out. Linux grants it to
//! root, to a process with `CAP_SYS_NICE`, or under an `RLIMIT_RTPRIO` at least the
//! priority asked (systemd's `LimitRTPRIO=`); elsewhere the call is refused and the caller
//! goes on at normal priority, saying so.

/// The `SCHED_FIFO` priority the live path asks for (of 1–99): above every normal thread,
/// below a `PREEMPT_RT` kernel's threaded interrupt handlers (50), so the serial port's and
/// the network's interrupts are still served first.
pub const LIVE_PRIORITY: u8 = 40;

/// Why the OS did not put a thread under real-time scheduling.
#[derive(Debug, Clone, thiserror::Error)]
#[error("real-time priority {priority} refused: {reason}")]
pub struct RealtimeRefused {
    /// The priority asked for.
    pub priority: u8,
    /// What the OS said.
    pub reason: String,
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` (1–99).
pub fn make_current_thread_realtime(priority: u8) -> Result<(), RealtimeRefused> {
    let refused = |reason: String| RealtimeRefused { priority, reason };
    #[cfg(unix)]
    {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
            set_thread_priority_and_policy, thread_native_id,
        };
        let value = ThreadPriorityValue::try_from(priority).map_err(refused)?;
        set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(value),
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
        )
        .map_err(|e| match e {
            thread_priority::Error::OS(code) => refused(format!(
                "{} (grant CAP_SYS_NICE or an RTPRIO limit of at least {priority}, e.g. systemd's LimitRTPRIO=)",
                std::io::Error::from_raw_os_error(code)
            )),
            other => refused(other.to_string()),
        })
    }
    #[cfg(not(unix))]
    {
        Err(refused("real-time scheduling is built for Unix only".into()))
    }
}

/// Whether the calling thread runs under `SCHED_FIFO`, and at which priority.
pub fn current_thread_fifo_priority() -> Option<i32> {
    #[cfg(unix)]
    {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, thread_native_id, thread_schedule_policy_param,
        };
        match thread_schedule_policy_param(thread_native_id()) {
            Ok((ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo), p)) => Some(p.sched_priority),
            _ => None,
        }
    }
    #[cfg(not(unix))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Granted (root, or a real-time limit): the thread reads back as FIFO at the priority
    /// asked. Refused: the reason names the priority and what to grant. Either way only
    /// the thread that asked changes.
    #[test]
    fn a_thread_is_made_fifo_or_told_why_not() {
        let other = std::thread::spawn(current_thread_fifo_priority);
        let asked =
            std::thread::spawn(|| (make_current_thread_realtime(LIVE_PRIORITY), current_thread_fifo_priority()));
        let (result, now) = match asked.join() {
            Ok(r) => r,
            Err(_) => panic!("the thread panicked"),
        };
        match result {
            Ok(()) => assert_eq!(now, Some(i32::from(LIVE_PRIORITY))),
            Err(e) => {
                assert_eq!(now, None);
                let text = e.to_string();
                assert!(text.contains("40") && text.contains("CAP_SYS_NICE"), "{text}");
            }
        }
        assert_eq!(other.join().ok().flatten(), None, "a thread that did not ask stays normal");
    }

    #[test]
    fn out_of_range_priorities_are_refused() {
        let e = std::thread::spawn(|| make_current_thread_realtime(120)).join().ok().and_then(Result::err);
        assert!(e.is_some_and(|e| e.priority == 120));
    }
}
