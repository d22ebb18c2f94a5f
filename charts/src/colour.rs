//! Colours: a qualitative palette for series and a hue wheel for many lines.

use plotters::style::{HSLColor, RGBColor};

/// An sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    pub(crate) fn plotters(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

const PALETTE: [Rgb; 8] = [
    Rgb(0x1b, 0x9e, 0x77),
    Rgb(0xd9, 0x5f, 0x02),
    Rgb(0x75, 0x70, 0xb3),
    Rgb(0xe7, 0x29, 0x8a),
    Rgb(0x66, 0xa6, 0x1e),
    Rgb(0xe6, 0xab, 0x02),
    Rgb(0xa6, 0x76, 0x1d),
    Rgb(0x1f, 0x78, 0xb4),
];

/// The `i`-th colour of the qualitative palette (Dark2), wrapping.
pub fn palette(i: usize) -> Rgb {
    PALETTE[i % PALETTE.len()]
}

/// Blue (compressed) through white (rest) to red (stretched) for an area ratio: saturated
/// at a ratio of 2^±0.8 (0.57 and 1.74).
pub fn stretch_colour(ratio: f64) -> Rgb {
    let u = (ratio.max(1e-6).log2() / 0.8).clamp(-1.0, 1.0);
    let (r, g, b) = if u >= 0.0 {
        (255.0, 255.0 * (1.0 - u), 255.0 * (1.0 - u))
    } else {
        (255.0 * (1.0 + u), 255.0 * (1.0 + u), 255.0)
    };
    Rgb(r.round() as u8, g.round() as u8, b.round() as u8)
}

/// Line `i` of many, spread around the hue wheel (47° apart) at 60 % saturation.
pub fn hue(i: usize) -> HSLColor {
    HSLColor(((i * 47) % 360) as f64 / 360.0, 0.6, 0.45)
}
