//! Ray casting against the shapes of a 2D world: line segments, circles and
//! boxes, with the distance queries the collision check needs and the angular
//! extent the lidar uses to cull beams.

use std::f64::consts::TAU;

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
    /// A solid rectangle, m; build it with [`Shape::rectangle`].
    Box {
        /// Centre.
        center: Point2<f64>,
        /// Half the side lengths along the box's own x and y axes.
        half_extents: Vector2<f64>,
        /// The box's x axis in the world, a unit vector (its heading's cos, sin).
        axis: Vector2<f64>,
    },
}

impl Shape {
    /// Distance along the ray `origin + t * dir` (`dir` a unit vector) to the
    /// first hit with `t >= 0`, if any. An origin inside a circle hits at 0.
    pub fn ray_hit(&self, origin: Point2<f64>, dir: Vector2<f64>) -> Option<f64> {
        match *self {
            Shape::Segment { from, to } => ray_segment(origin, dir, from, to),
            Shape::Circle { center, radius } => ray_circle(origin, dir, center, radius),
            Shape::Box {
                center,
                half_extents,
                axis,
            } => ray_box(
                to_box_frame(origin - center, axis),
                to_box_frame(dir, axis),
                half_extents,
            ),
        }
    }

    /// Shortest distance from `p` to the shape's boundary or interior, m
    /// (0 inside a circle or a box).
    pub fn distance_to(&self, p: Point2<f64>) -> f64 {
        match *self {
            Shape::Segment { from, to } => point_segment_distance(p, from, to),
            Shape::Circle { center, radius } => ((p - center).norm() - radius).max(0.0),
            Shape::Box {
                center,
                half_extents,
                axis,
            } => {
                let local = to_box_frame(p - center, axis);
                Vector2::new(
                    (local.x.abs() - half_extents.x).max(0.0),
                    (local.y.abs() - half_extents.y).max(0.0),
                )
                .norm()
            }
        }
    }

    /// A box of side lengths `size` (m) centred at `center`, its x axis at
    /// `yaw_rad` from the world's x axis.
    pub fn rectangle(center: Point2<f64>, size: Vector2<f64>, yaw_rad: f64) -> Shape {
        let (sin, cos) = yaw_rad.sin_cos();
        Shape::Box {
            center,
            half_extents: size / 2.0,
            axis: Vector2::new(cos, sin),
        }
    }

    /// The directions from `origin` in which a ray can hit the shape, as
    /// `(start_rad, span_rad)`: every hit direction lies within `span_rad`
    /// counter-clockwise of `start_rad` (world frame). An origin touching or
    /// inside the shape gives the full circle (`span_rad` = 2 pi).
    pub fn angular_extent(&self, origin: Point2<f64>) -> (f64, f64) {
        const FULL_CIRCLE: (f64, f64) = (0.0, TAU);
        match *self {
            Shape::Segment { from, to } => {
                if point_segment_distance(origin, from, to) < 1e-12 {
                    return FULL_CIRCLE;
                }
                extent_of_points(origin, from, &[to])
            }
            Shape::Circle { center, radius } => {
                let rel = center - origin;
                let distance = rel.norm();
                if distance <= radius {
                    return FULL_CIRCLE;
                }
                let half = (radius / distance).asin();
                (rel.y.atan2(rel.x) - half, 2.0 * half)
            }
            Shape::Box {
                center,
                half_extents: h,
                axis,
            } => {
                if self.distance_to(origin) <= 0.0 {
                    return FULL_CIRCLE;
                }
                let corner = |sx: f64, sy: f64| {
                    center + from_box_frame(Vector2::new(sx * h.x, sy * h.y), axis)
                };
                extent_of_points(
                    origin,
                    corner(1.0, 1.0),
                    &[corner(-1.0, 1.0), corner(-1.0, -1.0), corner(1.0, -1.0)],
                )
            }
        }
    }
}

/// Angular extent of a convex polygon (or a segment), given by its corners
/// `first` and `rest`, seen from an origin outside it: angles are measured
/// from the direction of `first`, from which no corner is pi or more away.
fn extent_of_points(origin: Point2<f64>, first: Point2<f64>, rest: &[Point2<f64>]) -> (f64, f64) {
    let reference = first - origin;
    let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
    for p in rest {
        let rel = p - origin;
        let angle = cross(reference, rel).atan2(reference.dot(&rel));
        lo = lo.min(angle);
        hi = hi.max(angle);
    }
    (reference.y.atan2(reference.x) + lo, hi - lo)
}

/// A world vector in the frame of a box whose x axis is `axis`.
fn to_box_frame(v: Vector2<f64>, axis: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(axis.x * v.x + axis.y * v.y, -axis.y * v.x + axis.x * v.y)
}

/// A vector in the frame of a box whose x axis is `axis`, in the world.
fn from_box_frame(v: Vector2<f64>, axis: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(axis.x * v.x - axis.y * v.y, axis.y * v.x + axis.x * v.y)
}

/// First hit of a ray with a solid axis-aligned box centred at the origin
/// (slab method); an origin inside hits at 0.
fn ray_box(origin: Vector2<f64>, dir: Vector2<f64>, half: Vector2<f64>) -> Option<f64> {
    let mut t_enter = 0.0_f64;
    let mut t_exit = f64::INFINITY;
    for axis in 0..2 {
        let (o, d, h) = (origin[axis], dir[axis], half[axis]);
        if d.abs() < 1e-12 {
            if o.abs() > h {
                return None;
            }
        } else {
            let (t0, t1) = ((-h - o) / d, (h - o) / d);
            t_enter = t_enter.max(t0.min(t1));
            t_exit = t_exit.min(t0.max(t1));
        }
    }
    (t_enter <= t_exit).then_some(t_enter)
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

    #[test]
    fn a_beam_hits_the_near_face_of_a_rotated_box() {
        let quarter = std::f64::consts::FRAC_PI_2;
        let boxed = Shape::rectangle(Point2::new(4.0, 0.0), Vector2::new(1.0, 2.0), quarter);
        // Rotated a quarter turn, the box is 2 m deep along x.
        let r = boxed.ray_hit(Point2::origin(), Vector2::x()).unwrap();
        assert!((r - 3.0).abs() < 1e-12);
        assert!(boxed.ray_hit(Point2::origin(), -Vector2::x()).is_none());
        assert_eq!(
            boxed.ray_hit(Point2::new(4.0, 0.2), Vector2::y()),
            Some(0.0)
        );
        assert!((boxed.distance_to(Point2::new(4.0, 1.5)) - 1.0).abs() < 1e-12);
        assert_eq!(boxed.distance_to(Point2::new(4.5, 0.3)), 0.0);
    }

    #[test]
    fn every_hit_lies_inside_the_angular_extent() {
        let shapes = [
            Shape::Segment {
                from: Point2::new(2.0, -1.0),
                to: Point2::new(-1.0, 3.0),
            },
            Shape::Circle {
                center: Point2::new(-2.0, -0.5),
                radius: 0.7,
            },
            Shape::rectangle(Point2::new(0.5, -3.0), Vector2::new(3.0, 0.4), 0.3),
        ];
        let origin = Point2::new(0.1, 0.2);
        for shape in shapes {
            let (start, span) = shape.angular_extent(origin);
            assert!(span < std::f64::consts::PI, "{shape:?}");
            for i in 0..3600 {
                let angle = i as f64 * TAU / 3600.0;
                let dir = Vector2::new(angle.cos(), angle.sin());
                if shape.ray_hit(origin, dir).is_some() {
                    let offset = (angle - start).rem_euclid(TAU);
                    assert!(offset <= span + 1e-9, "{shape:?} at {angle}");
                }
            }
        }
    }
}
