//! Support polygons in the sole plane and the ZMP's distance to their edge.
//!
//! - [`Sole`]: the sole rectangle of a foot, placed by a [`PlanarPose`] to give its 4 corners.
//! - [`ConvexPolygon<N>`]: the convex hull of up to `N` points in a fixed-size array,
//!   counter-clockwise; [`SupportPolygon`] is the 8-point one that holds both soles in double
//!   support.
//! - [`ConvexPolygon::signed_distance_m`]: the stability margin, positive inside.
//!
//! Coordinates are metres in the sole frame of the base foot (x forward, y left; see
//! [`crate::zmp`]), so "counter-clockwise" is seen from above. Nothing here allocates.

use nalgebra::Vector2;

use crate::error::GaitError;

/// The support polygon of a gait phase: room for both soles' corners.
pub type SupportPolygon = ConvexPolygon<8>;

/// A position and heading in the sole plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarPose {
    /// x of the origin, metres.
    pub x_m: f64,
    /// y of the origin, metres.
    pub y_m: f64,
    /// Heading about z, radians, counter-clockwise from the x axis.
    pub yaw_rad: f64,
}

impl PlanarPose {
    /// The pose at `(x_m, y_m)` turned by `yaw_rad`.
    #[must_use]
    pub const fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }

    /// A point given in the posed frame, expressed in the parent frame: `R(yaw) p + (x, y)`.
    #[must_use]
    pub fn transform_point(&self, point_m: Vector2<f64>) -> Vector2<f64> {
        let (sin, cos) = self.yaw_rad.sin_cos();
        Vector2::new(
            self.x_m + cos * point_m.x - sin * point_m.y,
            self.y_m + sin * point_m.x + cos * point_m.y,
        )
    }
}

/// A sole rectangle centred on the foot frame's origin: `length_m` along the foot's x axis,
/// `width_m` along its y axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sole {
    length_m: f64,
    width_m: f64,
}

impl Sole {
    /// A sole of `length_m` by `width_m` (LOCH's nominal sole is 0.24 m by 0.14 m).
    ///
    /// # Errors
    ///
    /// [`GaitError::InvalidSole`] unless both sides are finite and positive.
    pub fn new(length_m: f64, width_m: f64) -> Result<Self, GaitError> {
        let ok = |side: f64| side.is_finite() && side > 0.0;
        if ok(length_m) && ok(width_m) {
            Ok(Self { length_m, width_m })
        } else {
            Err(GaitError::InvalidSole { length_m, width_m })
        }
    }

    /// Length along the foot's x axis, metres.
    #[must_use]
    pub const fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Width along the foot's y axis, metres.
    #[must_use]
    pub const fn width_m(&self) -> f64 {
        self.width_m
    }

    /// The corners of the sole with the foot frame at `pose`, counter-clockwise from the
    /// rear right one: rear right, front right, front left, rear left (in foot coordinates
    /// `(-l/2, -w/2), (l/2, -w/2), (l/2, w/2), (-l/2, w/2)`).
    #[must_use]
    pub fn corners(&self, pose: &PlanarPose) -> [Vector2<f64>; 4] {
        let (hl, hw) = (0.5 * self.length_m, 0.5 * self.width_m);
        [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)].map(|(x, y)| pose.transform_point(Vector2::new(x, y)))
    }
}

/// A convex polygon of at most `N` vertices in a fixed-size array, counter-clockwise, with at
/// least 3 vertices and no two consecutive edges collinear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvexPolygon<const N: usize> {
    vertices: [Vector2<f64>; N],
    /// Unit normal of edge i (from vertex i to vertex i + 1), pointing inside.
    inward_normals: [Vector2<f64>; N],
    len: usize,
}

impl<const N: usize> ConvexPolygon<N> {
    /// The convex hull of `points` (at most `N` of them), by Andrew's monotone chain.
    ///
    /// Duplicate points and points on an edge are dropped, so the hull's vertices are a subset
    /// of `points`, counter-clockwise, starting at the one with the smallest x (smallest y
    /// among equals). Collinearity is decided by the sign of exact `f64` cross products, with
    /// no tolerance: a point a rounding error off an edge may stay a vertex (harmless for
    /// [`signed_distance_m`](Self::signed_distance_m)).
    ///
    /// # Errors
    ///
    /// - [`GaitError::TooManyPoints`] for more than `N` points;
    /// - [`GaitError::NonFinitePoint`] naming the first NaN or infinite point;
    /// - [`GaitError::DegeneratePolygon`] when the hull has fewer than 3 vertices (fewer than 3
    ///   distinct points, or all on one line).
    pub fn hull(points: &[Vector2<f64>]) -> Result<Self, GaitError> {
        if points.len() > N {
            return Err(GaitError::TooManyPoints { points: points.len(), capacity: N });
        }
        if let Some((index, p)) =
            points.iter().enumerate().find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(GaitError::NonFinitePoint { index, x_m: p.x, y_m: p.y });
        }
        let degenerate = |vertices| GaitError::DegeneratePolygon { vertices, min: 3 };

        // Sort by (x, y) with -0 made +0 (so equal points are adjacent), then drop duplicates.
        let mut buffer = [Vector2::zeros(); N];
        let sorted = buffer.get_mut(..points.len()).ok_or(degenerate(0))?;
        for (slot, p) in sorted.iter_mut().zip(points) {
            *slot = Vector2::new(p.x + 0.0, p.y + 0.0);
        }
        sorted.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        // In-place dedup: unique <= i < len, so both indices are in bounds.
        let mut unique = 0;
        for i in 0..sorted.len() {
            let p = sorted[i];
            if unique == 0 || sorted[unique - 1] != p {
                sorted[unique] = p;
                unique += 1;
            }
        }
        let sorted = sorted.get(..unique).unwrap_or(&[]);
        if unique < 3 {
            return Err(degenerate(unique));
        }

        // Lower chain left to right, upper chain right to left; each ends with the first point
        // of the other, which is dropped when they are joined.
        let mut lower = [Vector2::zeros(); N];
        let mut upper = [Vector2::zeros(); N];
        let n_lower = half_hull(sorted.iter(), &mut lower);
        let n_upper = half_hull(sorted.iter().rev(), &mut upper);
        let count = n_lower.saturating_sub(1) + n_upper.saturating_sub(1);
        if count < 3 {
            // At least 3 distinct points but all on one line: its two ends remain.
            return Err(degenerate(count));
        }
        let chain =
            lower.iter().take(n_lower.saturating_sub(1)).chain(upper.iter().take(n_upper.saturating_sub(1)));
        let mut vertices = [Vector2::zeros(); N];
        for (slot, v) in vertices.iter_mut().zip(chain) {
            *slot = *v;
        }
        // A hull never has more vertices than the points it came from (count <= len <= N).
        let mut polygon = Self { vertices, inward_normals: [Vector2::zeros(); N], len: count.min(N) };
        let mut normals = polygon.inward_normals;
        for (slot, (a, b)) in normals.iter_mut().zip(polygon.edges()) {
            // Distinct vertices: the edge has a positive length.
            let edge = b - a;
            *slot = Vector2::new(-edge.y, edge.x) / edge.norm();
        }
        polygon.inward_normals = normals;
        Ok(polygon)
    }

    /// The vertices, counter-clockwise.
    #[must_use]
    pub fn vertices(&self) -> &[Vector2<f64>] {
        self.vertices.get(..self.len).unwrap_or(&[])
    }

    /// Number of vertices (3 to `N`).
    #[must_use]
    pub const fn vertex_count(&self) -> usize {
        self.len
    }

    /// Enclosed area, m² (shoelace formula; positive, as the order is counter-clockwise).
    #[must_use]
    pub fn area_m2(&self) -> f64 {
        let twice: f64 = self.edges().map(|(a, b)| a.x * b.y - a.y * b.x).sum();
        0.5 * twice
    }

    /// The signed distance of `point_m` to the polygon's boundary, metres: positive inside (the
    /// distance to the nearest edge, i.e. the stability margin of a ZMP there), zero on the
    /// boundary, negative outside (minus the distance to the nearest point of the polygon).
    ///
    /// # Errors
    ///
    /// [`GaitError::NonFinitePoint`] (index 0) if `point_m` is NaN or infinite.
    pub fn signed_distance_m(&self, point_m: Vector2<f64>) -> Result<f64, GaitError> {
        if !(point_m.x.is_finite() && point_m.y.is_finite()) {
            return Err(GaitError::NonFinitePoint { index: 0, x_m: point_m.x, y_m: point_m.y });
        }
        // Inside a convex polygon the nearest boundary point is the foot of the perpendicular on
        // the nearest edge line; outside it is the nearest point of the nearest edge segment.
        let min_line_m = self
            .vertices()
            .iter()
            .zip(&self.inward_normals)
            .map(|(a, n)| n.dot(&(point_m - a)))
            .fold(f64::INFINITY, f64::min);
        if min_line_m >= 0.0 {
            return Ok(min_line_m);
        }
        let min_segment_sq_m2 = self
            .edges()
            .map(|(a, b)| {
                let edge = b - a;
                let to_point = point_m - a;
                let along = (edge.dot(&to_point) / edge.norm_squared()).clamp(0.0, 1.0);
                (to_point - edge * along).norm_squared()
            })
            .fold(f64::INFINITY, f64::min);
        Ok(-min_segment_sq_m2.sqrt())
    }

    /// Whether `point_m` lies inside or on the boundary (false for NaN).
    #[must_use]
    pub fn contains(&self, point_m: Vector2<f64>) -> bool {
        self.signed_distance_m(point_m).is_ok_and(|d| d >= 0.0)
    }

    /// The edges `(start, end)`, counter-clockwise, the last one closing the polygon.
    fn edges(&self) -> impl Iterator<Item = (Vector2<f64>, Vector2<f64>)> + '_ {
        let v = self.vertices();
        v.iter().copied().zip(v.iter().copied().cycle().skip(1))
    }
}

impl SupportPolygon {
    /// The support polygon of a single support phase: the outline of one sole.
    ///
    /// # Errors
    ///
    /// [`GaitError::NonFinitePoint`] if the pose is not finite.
    pub fn single_support(sole: &Sole, pose: &PlanarPose) -> Result<Self, GaitError> {
        Self::hull(&sole.corners(pose))
    }

    /// The support polygon of a double support phase: the smallest convex polygon covering
    /// both soles.
    ///
    /// # Errors
    ///
    /// [`GaitError::NonFinitePoint`] if a pose is not finite (index 0..3 base, 4..7 other).
    pub fn double_support(
        base_sole: &Sole,
        base_pose: &PlanarPose,
        other_sole: &Sole,
        other_pose: &PlanarPose,
    ) -> Result<Self, GaitError> {
        let [a, b, c, d] = base_sole.corners(base_pose);
        let [e, f, g, h] = other_sole.corners(other_pose);
        Self::hull(&[a, b, c, d, e, f, g, h])
    }
}

/// One monotone chain over points sorted by (x, y) (or reversed): keeps only left turns.
/// Returns how many points of `out` it filled.
fn half_hull<'a, const N: usize>(
    points: impl Iterator<Item = &'a Vector2<f64>>,
    out: &mut [Vector2<f64>; N],
) -> usize {
    let mut len = 0_usize;
    for &p in points {
        // 2 <= len <= N: both indices are in bounds.
        while len >= 2 {
            let (a, b) = (out[len - 2], out[len - 1]);
            let turn = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
            if turn > 0.0 {
                break;
            }
            len -= 1;
        }
        // len never exceeds the points seen so far, which are at most N.
        if let Some(slot) = out.get_mut(len) {
            *slot = p;
            len += 1;
        }
    }
    len
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    fn nominal_sole() -> Sole {
        Sole::new(0.24, 0.14).expect("valid sole")
    }

    fn assert_near(a: f64, b: f64, tol: f64, what: &str) {
        assert!((a - b).abs() <= tol, "{what}: {a} vs {b}");
    }

    #[test]
    fn sole_corners_follow_the_pose() {
        let sole = nominal_sole();
        let c = sole.corners(&PlanarPose::default());
        assert_eq!(c, [v(-0.12, -0.07), v(0.12, -0.07), v(0.12, 0.07), v(-0.12, 0.07)]);
        // Turned left by 90 degrees at (1, 2): the foot's x axis points along +y.
        let c = sole.corners(&PlanarPose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2));
        let expected = [v(1.07, 1.88), v(1.07, 2.12), v(0.93, 2.12), v(0.93, 1.88)];
        for (got, want) in c.iter().zip(&expected) {
            assert!((got - want).amax() < 1e-15, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn hull_of_two_soles_matches_hand_made_case() {
        // Right (base) foot at the origin, left foot 0.1 m ahead and 0.2 m left. The inner
        // corners (0.12, 0.07) and (-0.02, 0.13) fall inside the hull.
        let sole = nominal_sole();
        let polygon = SupportPolygon::double_support(
            &sole,
            &PlanarPose::default(),
            &sole,
            &PlanarPose::new(0.1, 0.2, 0.0),
        )
        .expect("valid polygon");
        let expected =
            [v(-0.12, -0.07), v(0.12, -0.07), v(0.22, 0.13), v(0.22, 0.27), v(-0.02, 0.27), v(-0.12, 0.07)];
        assert_eq!(polygon.vertex_count(), 6);
        for (got, want) in polygon.vertices().iter().zip(&expected) {
            assert!((got - want).amax() < 1e-15, "{got:?} vs {want:?}");
        }
        // Area: bounding box 0.34 x 0.34 minus two corner triangles 0.1 x 0.2 / 2.
        assert_near(polygon.area_m2(), 0.34 * 0.34 - 0.02, 1e-15, "area");
    }

    #[test]
    fn hull_drops_duplicates_and_collinear_points() {
        // A square with a repeated corner and a point in the middle of an edge.
        let points = [v(0.0, 0.0), v(1.0, 0.0), v(0.5, 0.0), v(1.0, 1.0), v(0.0, 1.0), v(1.0, 1.0)];
        let square = ConvexPolygon::<6>::hull(&points).expect("valid polygon");
        assert_eq!(square.vertices(), &[v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]);
    }

    #[test]
    fn signed_distance_of_a_sole() {
        let sole =
            SupportPolygon::single_support(&nominal_sole(), &PlanarPose::default()).expect("valid polygon");
        let d = |x, y| sole.signed_distance_m(v(x, y)).expect("finite point");
        assert_near(d(0.0, 0.0), 0.07, 1e-15, "centre: nearest long side");
        assert_near(d(0.1, 0.0), 0.02, 1e-15, "near the toe");
        assert_near(d(0.12, 0.0), 0.0, 1e-15, "on the toe edge");
        assert_near(d(-0.05, -0.07), 0.0, 1e-15, "on the right edge");
        assert_near(d(0.2, 0.0), -0.08, 1e-15, "in front");
        assert_near(d(0.15, 0.11), -0.05, 1e-15, "diagonal from the corner: hypot(0.03, 0.04)");
        assert!(sole.contains(v(0.0, 0.0)) && !sole.contains(v(0.0, 0.2)));
    }

    #[test]
    fn signed_distance_in_double_support() {
        let sole = nominal_sole();
        let polygon = SupportPolygon::double_support(
            &sole,
            &PlanarPose::default(),
            &sole,
            &PlanarPose::new(0.1, 0.2, 0.0),
        )
        .expect("valid polygon");
        let d = |x, y| polygon.signed_distance_m(v(x, y)).expect("finite point");
        // Midpoint of the slanted edge from (0.12, -0.07) to (0.22, 0.13).
        assert_near(d(0.17, 0.03), 0.0, 1e-15, "on the slanted edge");
        // The right foot's inner front corner: 0.014 / hypot(0.1, 0.2) from the slanted edge.
        assert_near(d(0.12, 0.07), 0.014 / 0.05_f64.sqrt(), 1e-15, "inner corner");
        // Between the feet, at the midpoint of the centres: closest to the slanted edges,
        // |0.1 * (0.1 + 0.07) - 0.2 * (0.05 - 0.12)| / hypot(0.1, 0.2) = 0.031 / sqrt(0.05)
        // (the four axis-aligned edges are 0.17 m away).
        assert_near(d(0.05, 0.1), 0.031 / 0.05_f64.sqrt(), 1e-15, "between the feet");
        // Outside past the slanted edge, along its normal (2, -1)/sqrt(5), by 0.05 m.
        let n = v(2.0, -1.0) / 5.0_f64.sqrt();
        let p = v(0.17, 0.03) + n * 0.05;
        assert_near(d(p.x, p.y), -0.05, 1e-15, "outside the slanted edge");
    }

    #[test]
    fn degenerate_and_bad_input_is_a_typed_error() {
        let degenerate = |vertices| Err(GaitError::DegeneratePolygon { vertices, min: 3 });
        assert_eq!(SupportPolygon::hull(&[]), degenerate(0));
        assert_eq!(SupportPolygon::hull(&[v(1.0, 1.0)]), degenerate(1));
        assert_eq!(SupportPolygon::hull(&[v(0.0, 0.0), v(1.0, 1.0)]), degenerate(2));
        assert_eq!(SupportPolygon::hull(&[v(0.5, 0.5); 4]), degenerate(1));
        assert_eq!(SupportPolygon::hull(&[v(0.0, 0.0), v(-0.0, 0.0), v(0.0, -0.0)]), degenerate(1));
        assert_eq!(SupportPolygon::hull(&[v(0.0, 0.0), v(1.0, 0.0), v(1.0, 0.0)]), degenerate(2));
        assert_eq!(
            SupportPolygon::hull(&[v(0.0, 0.0), v(1.0, 1.0), v(2.0, 2.0), v(0.5, 0.5)]),
            degenerate(2)
        );
        assert!(matches!(
            SupportPolygon::hull(&[v(0.0, 0.0), v(1.0, 0.0), v(f64::NAN, 1.0)]),
            Err(GaitError::NonFinitePoint { index: 2, .. })
        ));
        assert_eq!(
            SupportPolygon::hull(&[v(0.0, 0.0); 9]),
            Err(GaitError::TooManyPoints { points: 9, capacity: 8 })
        );
        assert_eq!(Sole::new(0.24, 0.0), Err(GaitError::InvalidSole { length_m: 0.24, width_m: 0.0 }));
        assert!(matches!(Sole::new(f64::NAN, 0.1), Err(GaitError::InvalidSole { .. })));
        assert!(matches!(
            SupportPolygon::single_support(&nominal_sole(), &PlanarPose::new(0.0, f64::INFINITY, 0.0)),
            Err(GaitError::NonFinitePoint { .. })
        ));
        let sole =
            SupportPolygon::single_support(&nominal_sole(), &PlanarPose::default()).expect("valid polygon");
        assert!(matches!(
            sole.signed_distance_m(v(f64::NAN, 0.0)),
            Err(GaitError::NonFinitePoint { index: 0, .. })
        ));
        assert!(!sole.contains(v(f64::NAN, 0.0)));
    }

    proptest! {
        #[test]
        fn hull_is_convex_ccw_and_covers_its_points(
            raw in prop::collection::vec((-1.0..1.0_f64, -1.0..1.0_f64), 0..=8)
        ) {
            let points: Vec<Vector2<f64>> = raw.iter().map(|&(x, y)| v(x, y)).collect();
            match SupportPolygon::hull(&points) {
                Ok(polygon) => {
                    let vs = polygon.vertices();
                    prop_assert!(vs.len() >= 3 && vs.len() <= points.len());
                    for (i, a) in vs.iter().enumerate() {
                        prop_assert!(points.contains(a), "vertex {a:?} not an input point");
                        let b = vs[(i + 1) % vs.len()];
                        let c = vs[(i + 2) % vs.len()];
                        let turn = (b - a).perp(&(c - b));
                        prop_assert!(turn > 0.0, "not a strict left turn at {b:?}");
                    }
                    prop_assert!(polygon.area_m2() > 0.0);
                    for p in &points {
                        let d = polygon.signed_distance_m(*p).expect("finite point");
                        prop_assert!(d >= -1e-12, "input point {p:?} outside by {d}");
                    }
                }
                Err(GaitError::DegeneratePolygon { vertices, .. }) => {
                    prop_assert!(vertices < 3);
                    // Degenerate only if all points lie on one line.
                    if let Some(&a) = points.first() {
                        for (p, q) in points.iter().zip(points.iter().skip(1)) {
                            prop_assert!((p - a).perp(&(q - a)).abs() < 1e-12);
                        }
                    }
                }
                Err(e) => prop_assert!(false, "unexpected error {e}"),
            }
        }

        #[test]
        fn signed_distance_agrees_with_containment_and_scales(
            x in -0.5..0.5_f64, y in -0.5..0.5_f64, yaw in -3.2..3.2_f64,
        ) {
            // Inside an axis-aligned sole the margin is min(distance to each side).
            let sole = nominal_sole();
            let pose = PlanarPose::new(0.0, 0.0, yaw);
            let polygon = SupportPolygon::single_support(&sole, &pose).expect("valid polygon");
            // The point in the foot's own frame.
            let (s, c) = yaw.sin_cos();
            let local = v(c * x + s * y, -s * x + c * y);
            let dx = 0.12 - local.x.abs();
            let dy = 0.07 - local.y.abs();
            let expected = if dx >= 0.0 && dy >= 0.0 {
                dx.min(dy)
            } else {
                -v(dx.min(0.0), dy.min(0.0)).norm()
            };
            let d = polygon.signed_distance_m(v(x, y)).expect("finite point");
            prop_assert!((d - expected).abs() < 1e-12, "{d} vs {expected}");
        }
    }
}
