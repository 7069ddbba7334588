//! The dodger service set: lidar acquisition, obstacle tracking, fuzzy
//! velocity control and wheel actuation as separate processes over iceoryx2,
//! and the runtime they share.

pub mod config;
pub mod replay;
pub mod runtime;
