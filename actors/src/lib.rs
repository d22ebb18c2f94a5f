//! The supervised actor spine of a capture session.
//!
//! * [`SessionSupervisor`] supervises every stage with the restart policy, limit and mailbox
//!   size from the session config; [`Spawner`] spawns stages under it.
//! * Stages talk through typed [`Edge`]s (a kameo `Recipient<M>` plus a full-queue policy),
//!   never to a concrete actor type, so a replay source can stand in for hardware. A full
//!   mailbox is counted and recorded as an event, never silent.
//! * Each stage owns a [`StageContext`] that survives restarts: its epoch (0 at the first
//!   start, +1 per restart) is recorded as a `pipeline_events` row on every (re)start, and its
//!   final state is kept in the [`StageRegistry`] for the session's final status.
//! * [`Recorder`] writes one stream through the session store.
//!
//! Restarts: kameo 0.22.2 replays the messages that reach an actor before its startup has
//! finished from a buffer, and drops the rest of that buffer if one of them panics; after a
//! supervised restart every queued message is in that buffer. So stages are handed out only
//! once started, and a panicking stage is restarted *in place* from kameo's `on_panic`
//! hook ([`restart_in_place`]): its state is rebuilt by `on_start` from a clone of its
//! `Args` while its mailbox stays, under the configured restart limit. Past the limit it
//! stops, and the kameo supervisor (whose `on_link_died` fires only for a child that stops
//! for good) marks it failed. Every `on_start` is therefore safe to repeat, and keeps its
//! cross-restart state behind an `Arc` in the args.

mod edge;
mod error;
mod events;
mod messages;
mod meters;
mod pace;
mod realtime;
mod recorder;
mod stage;
mod supervisor;

pub use edge::{Edge, EdgeStats, fan_out};
pub use error::{SpineError, error_chain};
pub use events::EventSink;
pub use messages::{CloseStream, Drain, Rows};
pub use meters::{MeterKind, Meters};
pub use pace::{Pace, Pacer};
pub use realtime::{LIVE_PRIORITY, RealtimeRefused, current_thread_fifo_priority, make_current_thread_realtime};
pub use recorder::{Recorder, RecorderArgs};
pub use stage::{StageContext, StageRegistry, StageState, StageStatus, heavy, restart_in_place, resume_after_panic};
pub use stretchcap_schemas::{Clock, ManualClock, SharedClock, SystemClock};
pub use supervisor::{QueueDepths, SessionSupervisor, Spawner, SupervisorArgs, flush_policy, own_threads_available};
