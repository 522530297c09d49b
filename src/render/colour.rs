//! Colours of the pictures: the sequential map of tensions and pressures, the diverging map of
//! principal stresses, the line colours of plots, the fixed colours (background, "no data",
//! text) and the shading and blending rules that turn a map colour into a pixel.

/// An sRGB colour, 8 bits per channel.
pub type Rgb = [u8; 3];

/// Background of the plot and the legend.
pub const BACKGROUND: Rgb = [255, 255, 255];
/// Triangles and cells whose value is undetermined. A neutral grey, outside both maps.
pub const NO_DATA: Rgb = [150, 150, 150];
/// Tick labels, titles and the colour bar's frame.
pub const TEXT: Rgb = [34, 34, 38];
/// Surfaces drawn only for context (the cells behind the stress glyphs).
pub const NEUTRAL_SURFACE: Rgb = [96, 110, 140];

/// Viridis (van der Walt & Smith, CC0), sampled at 17 evenly spaced points of [0, 1].
const VIRIDIS: [Rgb; 17] = [
    [68, 1, 84], [72, 24, 106], [71, 45, 123], [66, 64, 134], [59, 82, 139], [51, 99, 141],
    [44, 114, 142], [38, 130, 142], [33, 145, 140], [31, 160, 136], [40, 174, 128], [63, 188, 115],
    [94, 201, 98], [132, 212, 75], [173, 220, 48], [216, 226, 25], [253, 231, 37],
];

/// Colours of the lines of a plot, one per series in turn: Okabe & Ito's colour-blind-safe set
/// without its yellow (too pale on white), black last.
pub const CATEGORICAL: [Rgb; 7] = [[0, 114, 178], [213, 94, 0], [0, 158, 115], [204, 121, 167], [86, 180, 233], [230, 159, 0], [0, 0, 0]];

/// A blue–white–red diverging map (ColorBrewer RdBu, reversed): 0 is deep blue (most
/// compressive), 0.5 white, 1 deep red (most tensile).
const BLUE_WHITE_RED: [Rgb; 11] = [
    [5, 48, 97], [33, 102, 172], [67, 147, 195], [146, 197, 222], [209, 229, 240], [247, 247, 247],
    [253, 219, 199], [244, 165, 130], [214, 96, 77], [178, 24, 43], [103, 0, 31],
];

/// A colour map: piecewise-linear interpolation between evenly spaced stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColourMap {
    /// Perceptually uniform, dark (low) to bright (high): tensions and pressures.
    Viridis,
    /// Symmetric about its middle: signed principal stresses, 0 at the middle.
    BlueWhiteRed,
}

impl ColourMap {
    fn stops(self) -> &'static [Rgb] {
        match self {
            ColourMap::Viridis => &VIRIDIS,
            ColourMap::BlueWhiteRed => &BLUE_WHITE_RED,
        }
    }

    /// The colour at `t ∈ [0, 1]` (clamped; a NaN maps to [`NO_DATA`]): with stops `c_0 … c_n`,
    /// `s = t·n`, `i = ⌊s⌋`, the colour is `c_i + (s − i)(c_{i+1} − c_i)`, rounded per channel.
    pub fn at(self, t: f64) -> Rgb {
        if t.is_nan() {
            return NO_DATA;
        }
        let stops = self.stops();
        let n = stops.len() - 1;
        let s = t.clamp(0.0, 1.0) * n as f64;
        let i = (s.floor() as usize).min(n - 1);
        let f = s - i as f64;
        let (a, b) = (stops[i], stops[i + 1]);
        [0, 1, 2].map(|c| (a[c] as f64 + f * (b[c] as f64 - a[c] as f64)).round() as u8)
    }
}

/// The value range a colour map spans, `lo < hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValueRange {
    /// Value at the low end of the map.
    pub lo: f64,
    /// Value at the high end of the map (> `lo`).
    pub hi: f64,
}

impl ValueRange {
    /// The range of the finite values given; a single value `v` (or all equal) gets
    /// `[v − δ, v + δ]` with `δ = max(|v|·5 %, 1e-9)` so it maps to the middle of the map.
    /// `None` when there is no finite value.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.into_iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if lo > hi {
            return None;
        }
        if hi - lo <= 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
            let d = (0.05 * lo.abs()).max(1e-9);
            return Some(Self { lo: lo - d, hi: hi + d });
        }
        Some(Self { lo, hi })
    }

    /// A range symmetric about 0 that holds every finite value: `[−m, m]`, `m = max |v|`.
    pub fn symmetric(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let m = values.into_iter().filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, |m, v| m.max(v.abs()));
        if m == f64::NEG_INFINITY {
            return None;
        }
        let m = if m > 0.0 { m } else { 1.0 };
        Some(Self { lo: -m, hi: m })
    }

    /// `(v − lo) / (hi − lo)`: where `v` falls on the map.
    pub fn fraction(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }
}

/// Ambient share of the light: a surface seen edge-on keeps this fraction of its colour.
pub const AMBIENT: f64 = 0.35;

/// Lambert shading under a headlight (the light comes from the camera): the colour times
/// `AMBIENT + (1 − AMBIENT)·|cos φ|`, φ the angle between the surface normal and the viewing
/// direction (two-sided, since interfaces are seen from both sides). A surface facing the
/// camera keeps its colour exactly.
pub fn shade(colour: Rgb, cos_to_view: f64) -> Rgb {
    let k = AMBIENT + (1.0 - AMBIENT) * cos_to_view.abs().min(1.0);
    colour.map(|c| (c as f64 * k).round() as u8)
}

/// Alpha blending of `over` on top of `under`: `α·over + (1 − α)·under`, rounded per channel.
pub fn blend(under: Rgb, over: Rgb, alpha: f64) -> Rgb {
    [0, 1, 2].map(|c| (alpha * over[c] as f64 + (1.0 - alpha) * under[c] as f64).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_hit_their_stops_and_interpolate_between() {
        assert_eq!(ColourMap::Viridis.at(0.0), VIRIDIS[0]);
        assert_eq!(ColourMap::Viridis.at(1.0), VIRIDIS[16]);
        assert_eq!(ColourMap::Viridis.at(0.5), VIRIDIS[8]);
        assert_eq!(ColourMap::Viridis.at(-3.0), VIRIDIS[0]);
        assert_eq!(ColourMap::BlueWhiteRed.at(0.5), [247, 247, 247]);
        // Halfway between the first two stops of viridis: (68+72)/2, (1+24)/2 rounded up, (84+106)/2.
        assert_eq!(ColourMap::Viridis.at(0.5 / 16.0), [70, 13, 95]);
        assert_eq!(ColourMap::Viridis.at(f64::NAN), NO_DATA);
    }

    #[test]
    fn ranges() {
        let r = ValueRange::of([2.0, f64::NAN, 0.5, 1.0]).unwrap();
        assert_eq!((r.lo, r.hi), (0.5, 2.0));
        assert_eq!(r.fraction(1.25), 0.5);
        let one = ValueRange::of([2.0]).unwrap();
        assert!((one.fraction(2.0) - 0.5).abs() < 1e-12);
        assert!(ValueRange::of([f64::NAN]).is_none());
        let s = ValueRange::symmetric([-3.0, 1.0]).unwrap();
        assert_eq!((s.lo, s.hi), (-3.0, 3.0));
    }

    #[test]
    fn shading_keeps_a_facing_surface_and_dims_an_oblique_one() {
        assert_eq!(shade([200, 100, 50], -1.0), [200, 100, 50]);
        assert_eq!(shade([200, 100, 50], 0.0), [70, 35, 18]);
        assert_eq!(blend([0, 0, 0], [200, 100, 50], 0.5), [100, 50, 25]);
    }
}
