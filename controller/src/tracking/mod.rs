//! Obstacle tracking (SPEC.md section 1); being written.
