//! Following a preplanned path: a list of waypoints, the last one the goal
//! (ALGORITHM.md section 3; planning the path is out of scope).

use nalgebra::Point2;

/// Progress along a list of waypoints in the odometry frame, m.
#[derive(Debug, Clone, PartialEq)]
pub struct PathFollower {
    waypoints: Vec<Point2<f64>>,
    next: usize,
    tolerance_m: f64,
}

impl PathFollower {
    /// A follower at the start of `waypoints`; a waypoint counts as reached
    /// within `tolerance_m` of it.
    pub fn new(waypoints: &[Point2<f64>], tolerance_m: f64) -> Self {
        Self {
            waypoints: waypoints.to_vec(),
            next: 0,
            tolerance_m,
        }
    }

    /// Replaces the path and starts again from its first waypoint. Reuses
    /// the buffer, so a path no longer than the previous ones allocates nothing.
    pub fn set_path(&mut self, waypoints: &[Point2<f64>]) {
        self.waypoints.clear();
        self.waypoints.extend_from_slice(waypoints);
        self.next = 0;
    }

    /// Makes room for routes of up to `waypoints` waypoints, so that
    /// [`Self::set_path`] with one allocates nothing.
    pub fn reserve(&mut self, waypoints: usize) {
        self.waypoints
            .reserve(waypoints.saturating_sub(self.waypoints.len()));
    }

    /// Marks every waypoint within tolerance of `position` in turn as reached
    /// and returns the one to head for now, or `None` once the goal is reached.
    pub fn advance(&mut self, position: Point2<f64>) -> Option<Point2<f64>> {
        while let Some(&waypoint) = self.waypoints.get(self.next) {
            if (waypoint - position).norm() > self.tolerance_m {
                return Some(waypoint);
            }
            self.next += 1;
        }
        None
    }

    /// Index of the waypoint being approached (the waypoint count once done).
    pub fn next_index(&self) -> usize {
        self.next
    }

    /// Whether the last waypoint has been reached.
    pub fn done(&self) -> bool {
        self.next >= self.waypoints.len()
    }

    /// The waypoints, m.
    pub fn waypoints(&self) -> &[Point2<f64>] {
        &self.waypoints
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reached_waypoints_are_passed_in_order_until_the_goal() {
        let mut path = PathFollower::new(&[Point2::new(1.0, 0.0), Point2::new(2.0, 0.0)], 0.15);
        assert_eq!(path.advance(Point2::origin()), Some(Point2::new(1.0, 0.0)));
        assert_eq!(
            path.advance(Point2::new(0.9, 0.0)),
            Some(Point2::new(2.0, 0.0))
        );
        assert_eq!(path.next_index(), 1);
        assert_eq!(path.advance(Point2::new(1.95, 0.05)), None);
        assert!(path.done());
    }

    #[test]
    fn a_route_that_revisits_its_points_is_driven_to_its_end() {
        let (a, b) = (Point2::new(6.0, 0.0), Point2::origin());
        let mut path = PathFollower::new(&[a, b, a], 0.15);
        // At the start, which is the second waypoint: it does not count yet.
        assert_eq!(path.advance(b), Some(a));
        assert_eq!(path.advance(a), Some(b));
        assert_eq!(path.advance(b), Some(a));
        assert!(!path.done());
        assert_eq!(path.advance(a), None);
        assert!(path.done());
    }
}
