//! The algorithms of dodger (SPEC.md), pure and deterministic, with no IPC.

pub mod config;
pub mod fuzzy;
pub mod geometry;
pub mod robot;
pub mod tracking;
