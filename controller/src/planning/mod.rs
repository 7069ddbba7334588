//! Where the robot goes and how fast it may get there, beyond the fuzzy law:
//!
//! - [`crossing`]: candidate motions rolled out against the predicted
//!   traffic, so the robot crosses behind walkers, goes round them or waits
//!   outside their lanes;
//! - [`traffic`]: lane memory, where moving obstacles walk back and forth;
//! - [`route`]: detours round the ends of the lanes in the way;
//! - [`steering`]: the local target (waypoint or gap) and Eq. 1;
//! - [`path`]: following the preplanned path, waypoint by waypoint.

pub mod crossing;
pub mod path;
pub mod route;
pub mod steering;
pub mod traffic;
