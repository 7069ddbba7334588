//! The runtime shared by dodger's service processes and the code behind their binaries.

pub mod replay;
