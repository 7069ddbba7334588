//! Ray casting against the shapes of a 2D world: line segments and circles.

use nalgebra::{Point2, Vector2};

/// A shape a lidar beam can hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A line segment between two points, m.
    Segment {
        /// One end.
        from: Point2<f64>,
        /// The other end.
        to: Point2<f64>,
    },
    /// A circle (solid disc), m.
    Circle {
        /// Centre.
        center: Point2<f64>,
        /// Radius.
        radius: f64,
    },
}

impl Shape {
    /// Distance along the ray `origin + t * dir` (`dir` a unit vector) to the
    /// first hit with `t >= 0`, if any. An origin inside a circle hits at 0.
    pub fn ray_hit(&self, origin: Point2<f64>, dir: Vector2<f64>) -> Option<f64> {
        match *self {
            Shape::Segment { from, to } => ray_segment(origin, dir, from, to),
            Shape::Circle { center, radius } => ray_circle(origin, dir, center, radius),
        }
    }

    /// Shortest distance from `p` to the shape's boundary or interior, m
    /// (0 inside a circle).
    pub fn distance_to(&self, p: Point2<f64>) -> f64 {
        match *self {
            Shape::Segment { from, to } => point_segment_distance(p, from, to),
            Shape::Circle { center, radius } => ((p - center).norm() - radius).max(0.0),
        }
    }
}

/// First hit of a ray with a segment.
pub fn ray_segment(
    origin: Point2<f64>,
    dir: Vector2<f64>,
    from: Point2<f64>,
    to: Point2<f64>,
) -> Option<f64> {
    let edge = to - from;
    let denom = cross(dir, edge);
    if denom.abs() < 1e-12 {
        return None; // parallel: a grazing beam sees nothing
    }
    let rel = from - origin;
    let t = cross(rel, edge) / denom;
    let u = cross(rel, dir) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

/// First hit of a ray with a solid disc.
pub fn ray_circle(
    origin: Point2<f64>,
    dir: Vector2<f64>,
    center: Point2<f64>,
    radius: f64,
) -> Option<f64> {
    let rel = origin - center;
    let b = rel.dot(&dir);
    let c = rel.norm_squared() - radius * radius;
    if c <= 0.0 {
        return Some(0.0);
    }
    let disc = b * b - c;
    if disc < 0.0 || b > 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

/// Shortest distance from a point to a segment, m.
pub fn point_segment_distance(p: Point2<f64>, from: Point2<f64>, to: Point2<f64>) -> f64 {
    let edge = to - from;
    let len2 = edge.norm_squared();
    let t = if len2 > 0.0 {
        ((p - from).dot(&edge) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (from + edge * t)).norm()
}

fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Distance to the nearest hit among `shapes`, if any.
pub fn cast(shapes: &[Shape], origin: Point2<f64>, dir: Vector2<f64>) -> Option<f64> {
    shapes
        .iter()
        .filter_map(|s| s.ray_hit(origin, dir))
        .min_by(f64::total_cmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_beam_towards_a_wall_hits_at_the_known_range() {
        let wall = Shape::Segment {
            from: Point2::new(3.0, -5.0),
            to: Point2::new(3.0, 5.0),
        };
        let r = wall.ray_hit(Point2::new(1.0, 0.0), Vector2::new(1.0, 0.0));
        assert!((r.unwrap() - 2.0).abs() < 1e-12);
        let diagonal = Vector2::new(1.0, 1.0).normalize();
        let r = wall.ray_hit(Point2::origin(), diagonal).unwrap();
        assert!((r - 3.0 * 2f64.sqrt()).abs() < 1e-12);
        assert!(wall.ray_hit(Point2::origin(), -Vector2::x()).is_none());
    }

    #[test]
    fn a_beam_hits_the_near_side_of_a_circle() {
        let disc = Shape::Circle {
            center: Point2::new(5.0, 0.0),
            radius: 1.0,
        };
        let r = disc.ray_hit(Point2::origin(), Vector2::x()).unwrap();
        assert!((r - 4.0).abs() < 1e-12);
        assert!(disc.ray_hit(Point2::origin(), Vector2::y()).is_none());
        assert_eq!(disc.ray_hit(Point2::new(5.2, 0.0), Vector2::y()), Some(0.0));
    }

    #[test]
    fn cast_returns_the_nearest_of_several_hits() {
        let shapes = [
            Shape::Circle {
                center: Point2::new(5.0, 0.0),
                radius: 0.5,
            },
            Shape::Circle {
                center: Point2::new(2.0, 0.0),
                radius: 0.5,
            },
        ];
        let r = cast(&shapes, Point2::origin(), Vector2::x()).unwrap();
        assert!((r - 1.5).abs() < 1e-12);
    }
}
