//! How the set meets the operating system, in one test binary (they share
//! their set-up, and one binary links once): who may open its shared
//! memory ([`access`]), and the systemd units and configuration file that
//! `dodger install` writes ([`deployment`]).

#[path = "../support/mod.rs"]
mod support;

mod access;
mod deployment;
