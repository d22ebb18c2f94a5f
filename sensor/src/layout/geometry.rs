//! Strip shapes → polygons (geo), and the small geometric helpers cells need.

use geo::{Area, BooleanOps, Buffer, Centroid, Coord, LineString, MultiPolygon, Polygon};

use crate::layout::spec::ShapeSpec;

/// Segments used to approximate a circle.
pub const CIRCLE_SEGMENTS: usize = 32;

fn ring(points: &[[f64; 2]]) -> LineString<f64> {
    LineString::from(points.iter().map(|p| Coord { x: p[0], y: p[1] }).collect::<Vec<_>>())
}

/// A regular polygon approximating the circle of `radius` around `center`, counter-clockwise.
pub fn circle_polygon(center: [f64; 2], radius: f64) -> Polygon<f64> {
    let pts: Vec<[f64; 2]> = (0..CIRCLE_SEGMENTS)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / CIRCLE_SEGMENTS as f64;
            [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
        })
        .collect();
    Polygon::new(ring(&pts), vec![])
}

/// The largest coordinate, width or radius a layout may have, mm (100 m: no sensor is
/// near it). The polygon operations (geo's boolean ops, over i_overlay's fixed-point
/// grid) panic on coordinates they cannot represent; the fuzzer found one at 2.3e167 mm.
pub const MAX_COORDINATE_MM: f64 = 1e5;

/// Every coordinate of `points` finite and within [`MAX_COORDINATE_MM`], or why not.
pub fn check_coordinates(points: &[[f64; 2]]) -> Result<(), String> {
    match points.iter().flatten().find(|v| !(v.is_finite() && v.abs() <= MAX_COORDINATE_MM)) {
        Some(v) => Err(format!("the coordinate {v} mm is not a finite number within ±{MAX_COORDINATE_MM} mm")),
        None => Ok(()),
    }
}

/// The region covered by one shape, or why it is degenerate.
pub fn shape_region(shape: &ShapeSpec) -> Result<MultiPolygon<f64>, String> {
    match shape {
        ShapeSpec::Polygon { polygon } => check_coordinates(polygon)?,
        ShapeSpec::Polyline { polyline, width } => {
            check_coordinates(polyline)?;
            check_coordinates(&[[*width, 0.0]])?;
        }
        ShapeSpec::Circle { circle, radius } => check_coordinates(&[*circle, [*radius, 0.0]])?,
    }
    match shape {
        ShapeSpec::Polygon { polygon } => {
            if polygon.len() < 3 {
                return Err(format!("a polygon needs at least 3 points, has {}", polygon.len()));
            }
            let p = Polygon::new(ring(polygon), vec![]);
            if p.unsigned_area() <= 0.0 {
                return Err("a polygon has zero area".into());
            }
            Ok(MultiPolygon::new(vec![p]))
        }
        ShapeSpec::Polyline { polyline, width } => {
            if polyline.len() < 2 {
                return Err("a polyline needs at least 2 points".into());
            }
            if !width.is_finite() || *width <= 0.0 {
                return Err(format!("a polyline needs a positive width, has {width}"));
            }
            Ok(ring(polyline).buffer(width / 2.0))
        }
        ShapeSpec::Circle { circle, radius } => {
            if !radius.is_finite() || *radius <= 0.0 {
                return Err(format!("a circle needs a positive radius, has {radius}"));
            }
            Ok(MultiPolygon::new(vec![circle_polygon(*circle, *radius)]))
        }
    }
}

/// The union of `shapes`.
pub fn union_of(shapes: &[ShapeSpec]) -> Result<MultiPolygon<f64>, String> {
    let mut acc: Option<MultiPolygon<f64>> = None;
    for s in shapes {
        let region = shape_region(s)?;
        acc = Some(match acc {
            None => region,
            Some(a) => a.union(&region),
        });
    }
    acc.ok_or_else(|| "no shapes".to_string())
}

/// Area-weighted centroid of a region (0,0 if empty).
pub fn centroid(region: &MultiPolygon<f64>) -> [f64; 2] {
    region.centroid().map_or([0.0, 0.0], |c| [c.x(), c.y()])
}

/// The polygons of `region` whose area exceeds `min_area`.
pub fn significant_parts(region: &MultiPolygon<f64>, min_area: f64) -> Vec<Polygon<f64>> {
    region.0.iter().filter(|p| p.unsigned_area() > min_area).cloned().collect()
}
