//! The service set through real device bytes, in one test binary (they
//! share their set-up, and one binary links once): the emulated lidars
//! ([`lidar`]), the emulated wheel boards and their probe ([`wheels`]), and
//! the whole robot on both ([`robot`]). Tests that drive a whole run take a
//! [`support::RunSlot`] first, so at most two runs share the machine.

#[path = "../support/mod.rs"]
mod support;

mod lidar;
mod robot;
mod wheels;
