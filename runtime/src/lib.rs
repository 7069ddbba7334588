//! The runtime every process of the set shares: the time base, fixed-rate
//! ticks and deadlines, the waiter the loops sleep on, cycle timing, the
//! IPC glue, real-time setup and logging; and [`stage`], the one loop every
//! process runs its [`stage::Stage`] on, with [`health`] reporting each cycle.

pub mod clock;
pub mod cycle;
pub mod health;
pub mod ipc;
pub mod logging;
pub mod realtime;
pub mod stage;
pub mod ticker;
pub mod waiter;
