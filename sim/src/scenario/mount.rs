//! How the sensor sheet sits on its limb (or table) before any deformation: each mesh vertex
//! gets a base position and an outward normal in the limb frame.

use std::f64::consts::TAU;

use stretchcap_sensor::{Layout, Topology};

use crate::geom::V3;
use crate::scenario::spec::{LimbSpec, PlacementSpec};

/// Where a vertex sits on the undeformed limb.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Seat {
    /// On a limb of radius `radius` around the z axis: angle `theta` (rad), axial `z` (mm).
    Limb {
        /// Angle around the limb, rad.
        theta: f64,
        /// Axial position, mm.
        z: f64,
        /// The limb's radius, mm.
        radius: f64,
    },
    /// On a table, the plane z = 0: `x`, `y` in mm.
    Table {
        /// Table x, mm.
        x: f64,
        /// Table y, mm.
        y: f64,
    },
}

impl Seat {
    /// The base position, mm.
    pub fn position(&self) -> V3 {
        match *self {
            Seat::Limb { theta, z, radius } => [radius * theta.cos(), radius * theta.sin(), z],
            Seat::Table { x, y } => [x, y, 0.0],
        }
    }

    /// The seat moved over the skin by `along` mm along the limb and `around` mm around it
    /// (a sheet sliding); a seat on a table stays.
    pub fn slid(&self, along: f64, around: f64) -> Seat {
        match *self {
            Seat::Limb { theta, z, radius } => Seat::Limb { theta: theta + around / radius, z: z + along, radius },
            table => table,
        }
    }

    /// The outward (away from the limb, or up from the table) unit normal.
    pub fn normal(&self) -> V3 {
        match *self {
            Seat::Limb { theta, .. } => [theta.cos(), theta.sin(), 0.0],
            Seat::Table { .. } => [0.0, 0.0, 1.0],
        }
    }
}

/// Why a sensor cannot be mounted as asked.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MountError {
    /// A flat sensor wrapped around a limb thinner than itself would overlap itself.
    #[error("a {width:.1} mm wide sheet wrapped around a limb of radius {radius:.1} mm overlaps itself")]
    Overlap {
        /// The sheet's width, mm.
        width: f64,
        /// The limb radius, mm.
        radius: f64,
    },
    /// A radius that is not a positive number.
    #[error("limb.radius_mm must be positive, got {0}")]
    Radius(f64),
    /// A pre-stretch no sheet survives.
    #[error("placement.prestretch must lie between -0.5 and 1 (a sheet stretched to 0.5-2 times its size), got {0}")]
    Prestretch(f64),
}

/// The seat of every flat-plane point of a layout.
#[derive(Clone, Debug, PartialEq)]
pub struct Mount {
    topology: Topology,
    x_mid: f64,
    y_mid: f64,
    /// Limb radius for a limb-borne sensor.
    pub radius: Option<f64>,
    rotate: f64,
    shift: [f64; 2],
    /// Circumferential stretch of the seated sheet, 1 + pre-stretch.
    hoop: f64,
}

impl Mount {
    /// The mount of `layout` on `limb`, put on with `placement`.
    pub fn new(layout: &Layout, limb: &LimbSpec, placement: &PlacementSpec) -> Result<Mount, MountError> {
        let (lo, hi) = bounds(&layout.outline);
        let x_mid = 0.5 * (lo[0] + hi[0]);
        let y_mid = 0.5 * (lo[1] + hi[1]);
        let hoop = 1.0 + placement.prestretch;
        if !(hoop > 0.5 && hoop < 2.0) {
            return Err(MountError::Prestretch(placement.prestretch));
        }
        let radius = match (layout.topology, limb.radius_mm) {
            (Topology::Cylinder { x_min, x_max }, _) => Some((x_max - x_min) * hoop / TAU),
            (Topology::Flat | Topology::Wrapped { .. }, Some(r)) if r.is_nan() || r <= 0.0 || !r.is_finite() => {
                return Err(MountError::Radius(r));
            }
            (Topology::Flat | Topology::Wrapped { .. }, Some(r)) if (hi[0] - lo[0]) * hoop > TAU * r => {
                return Err(MountError::Overlap { width: hi[0] - lo[0], radius: r });
            }
            (Topology::Flat | Topology::Wrapped { .. }, r) => r,
        };
        Ok(Mount {
            topology: layout.topology,
            x_mid,
            y_mid,
            radius,
            rotate: placement.rotate_deg.to_radians(),
            shift: placement.shift_mm,
            hoop,
        })
    }

    /// The seat of flat-plane point `p`.
    pub fn seat(&self, p: [f64; 2]) -> Seat {
        match (self.topology, self.radius) {
            (Topology::Cylinder { x_min, x_max }, Some(radius)) => Seat::Limb {
                theta: TAU * (p[0] - x_min) / (x_max - x_min) + self.rotate,
                z: p[1] - self.y_mid + self.shift[0],
                radius,
            },
            (_, Some(radius)) => Seat::Limb {
                theta: (p[0] - self.x_mid) * self.hoop / radius + self.rotate,
                z: p[1] - self.y_mid + self.shift[0],
                radius,
            },
            (_, None) => {
                let (x, y) = (p[0] - self.x_mid, p[1] - self.y_mid);
                let (s, c) = self.rotate.sin_cos();
                Seat::Table { x: c * x - s * y + self.shift[0], y: s * x + c * y + self.shift[1] }
            }
        }
    }
}

fn bounds(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    points.iter().fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), p| {
        ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
    })
}
