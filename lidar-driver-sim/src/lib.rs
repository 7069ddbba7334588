//! The simulated world of dodger: walls, static and moving obstacles, a
//! differential-drive robot and a ray-cast 2D lidar, deterministic from a seed.
//!
//! This crate is being built up; so far it holds the ray casting.

pub mod raycast;
