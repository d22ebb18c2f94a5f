//! Layout errors: each names the layout file and the strip, cell or key at fault.

/// Why a layout was rejected.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    /// The TOML is malformed or does not fit the layout format.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The layout file.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The outline is not a closed ring of at least three distinct points.
    #[error("{file}: outline: {detail}")]
    Outline {
        /// The layout file.
        file: String,
        /// What is wrong.
        detail: String,
    },
    /// A strip's geometry is unusable (no shapes, zero width, degenerate polygon).
    #[error("{file}: strip `{strip}`: {detail}")]
    Strip {
        /// The layout file.
        file: String,
        /// The strip's name.
        strip: String,
        /// What is wrong.
        detail: String,
    },
    /// Two strips of the same layer overlap (they would short each other).
    #[error("{file}: {layer} strips `{a}` and `{b}` overlap ({area_mm2:.3} mm²); strips of one layer must be disjoint")]
    SameLayerOverlap {
        /// The layout file.
        file: String,
        /// `top` or `bottom`.
        layer: &'static str,
        /// One strip.
        a: String,
        /// The other strip.
        b: String,
        /// The overlapping area.
        area_mm2: f64,
    },
    /// A top and a bottom strip overlap in more than one place (the paper's layouts cross each
    /// pair at most once, so that every cell is a single capacitor).
    #[error(
        "{file}: strips `{top}` (top) and `{bottom}` (bottom) cross {count} times; each pair may cross at most once"
    )]
    MultipleCrossings {
        /// The layout file.
        file: String,
        /// The top strip.
        top: String,
        /// The bottom strip.
        bottom: String,
        /// How many separate overlaps.
        count: usize,
    },
    /// The topology cannot be built (a wrapping radius that is not positive, or too small
    /// for the sheet).
    #[error("{file}: topology: {detail}")]
    Topology {
        /// The layout file.
        file: String,
        /// What is wrong.
        detail: String,
    },
    /// A name in the layout refers to nothing (an unknown strip, a marker cell that does not exist).
    #[error("{file}: {what}")]
    Reference {
        /// The layout file.
        file: String,
        /// What could not be found.
        what: String,
    },
}
