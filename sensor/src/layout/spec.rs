//! The layout file format (TOML), as written by people and generators.
//!
//! Coordinates are millimetres in the flat sensor plane. A strip is the union of its shapes:
//! polygons, polylines with a width (traces, round caps), and circles (round cells).
//!
//! ```toml
//! name = "paper-3x2"
//! [topology]
//! kind = "flat"            # or "cylinder": the outline's left and right edges are glued;
//!                           # or "wrapped" with radius_mm = 55.0: worn rolled, edges open
//! [outline]
//! points = [[0, 0], [90, 0], [90, 60], [0, 60], [0, 0]]   # a closed ring
//! [[top]]
//! name = "1"
//! group = 0                # sub-sensors read in parallel have their own groups
//! pad = [5, -5]            # where its connector pad is
//! shapes = [{ polygon = [[0, 5], [90, 5], [90, 25], [0, 25]] }]
//! [[bottom]]
//! name = "A"
//! shapes = [{ polyline = [[15, 0], [15, 60]], width = 20 }, { circle = [15, 15], radius = 8 }]
//! [markers]
//! cells = [["1", "A"], ["2", "A"], ["1", "B"]]   # cells (top, bottom) that carry mocap markers
//! frame = [["1", "A"], ["2", "A"], ["1", "B"]]   # the three that define the local frame
//! ```

use serde::{Deserialize, Serialize};

/// A whole layout file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayoutSpec {
    /// A short name.
    pub name: String,
    /// What the layout is and where it comes from.
    #[serde(default)]
    pub description: String,
    /// Flat or cylinder.
    #[serde(default)]
    pub topology: TopologySpec,
    /// The sensor's outline (the cut line).
    pub outline: OutlineSpec,
    /// Strips of the top conductive layer.
    pub top: Vec<StripSpec>,
    /// Strips of the bottom conductive layer.
    pub bottom: Vec<StripSpec>,
    /// The marker cells.
    pub markers: MarkerSpec,
}

/// The topology of the worn sensor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TopologySpec {
    /// A flat sheet.
    #[default]
    Flat,
    /// Glued into a tube: the outline's edges at minimum and maximum x meet (circumference =
    /// the outline's width).
    Cylinder,
    /// A flat sheet worn wrapped around a limb of radius `radius_mm`, its edges not joined:
    /// its rest shape is the sheet rolled onto that cylinder, x around it, y along it (the
    /// paper's "canonical shape corresponding to the chosen topology" for a sheet worn so).
    Wrapped {
        /// The radius it is worn at, mm.
        radius_mm: f64,
    },
}

/// The outline ring.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutlineSpec {
    /// The ring's points; the last must repeat the first.
    pub points: Vec<[f64; 2]>,
}

/// One shape of a strip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum ShapeSpec {
    /// A simple polygon (implicitly closed).
    Polygon {
        /// Its vertices.
        polygon: Vec<[f64; 2]>,
    },
    /// A polyline swept with a width (round joins and caps).
    Polyline {
        /// Its points.
        polyline: Vec<[f64; 2]>,
        /// Its full width.
        width: f64,
    },
    /// A disc.
    Circle {
        /// Its center.
        circle: [f64; 2],
        /// Its radius.
        radius: f64,
    },
}

/// One electrode strip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StripSpec {
    /// Its name, unique within its layer.
    pub name: String,
    /// The sub-sensor it belongs to; groups are read in parallel, and strips of different
    /// groups never form cells.
    #[serde(default)]
    pub group: u32,
    /// Where its connector pad is.
    #[serde(default)]
    pub pad: Option<[f64; 2]>,
    /// Its shapes, united.
    pub shapes: Vec<ShapeSpec>,
}

/// Which cells carry mocap markers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerSpec {
    /// Marker cells as `[top strip, bottom strip]`.
    pub cells: Vec<[String; 2]>,
    /// The three marker cells that define the local frame.
    pub frame: [[String; 2]; 3],
}
