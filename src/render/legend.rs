//! The colour bar: the map from its low end (bottom) to its high end (top), a frame, ticks at
//! round values with their labels, the quantity's name and unit above, and a "no data" swatch
//! below when some values are undetermined.

use super::camera::Rect;
use super::colour::{ColourMap, NO_DATA, Rgb, TEXT, ValueRange};
use super::picture::{Picture, text_width};

/// What a colour bar shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourBar {
    pub map: ColourMap,
    pub range: ValueRange,
    /// The quantity, e.g. "tension γ".
    pub title: String,
    /// Its unit, e.g. "relative, mean 1" or "tension / µm".
    pub unit: String,
    /// Draw the "no data" swatch.
    pub no_data: bool,
}

/// Round tick values inside `[lo, hi]`: multiples of a step `s = m·10^k`, `m ∈ {1, 2, 5}`, the
/// smallest such step giving at most `max_ticks` intervals over the range.
pub fn ticks(range: ValueRange, max_ticks: usize) -> Vec<f64> {
    let span = range.hi - range.lo;
    if !(span > 0.0 && span.is_finite()) {
        return Vec::new();
    }
    let raw = span / max_ticks.max(2) as f64;
    let base = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * base).find(|s| span / s <= max_ticks as f64).unwrap_or(10.0 * base);
    let first = (range.lo / step).ceil() as i64;
    let last = (range.hi / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// A tick label with as many decimals as the spacing of the ticks needs (no "-0").
pub fn tick_label(value: f64, ticks: &[f64]) -> String {
    let step = if ticks.len() >= 2 { (ticks[1] - ticks[0]).abs() } else { value.abs().max(1e-12) };
    let decimals = (-step.log10().floor()).clamp(0.0, 8.0) as usize;
    let value = if value.abs() < 1e-9 * step { 0.0 } else { value };
    format!("{value:.decimals$}")
}

/// Row of the bar's pixel showing the fraction `f` of the map (1 at the top row, 0 at the bottom).
pub fn bar_row(bar: Rect, f: f64) -> i64 {
    bar.y as i64 + ((1.0 - f.clamp(0.0, 1.0)) * (bar.height.saturating_sub(1)) as f64).round() as i64
}

impl ColourBar {
    /// Draws the bar into `bar` (gradient, frame, ticks, labels to its right, title and unit
    /// above, the "no data" swatch below). Row `r` of the bar shows the map at
    /// `1 − r / (height − 1)`: the top row is the map at the range's high end, the bottom row at its low end.
    pub fn draw(&self, picture: &mut Picture, bar: Rect, zoom: u32) {
        let (x, y, w, h) = (bar.x as i64, bar.y as i64, bar.width as i64, bar.height as i64);
        for r in 0..h {
            let f = if h > 1 { 1.0 - r as f64 / (h - 1) as f64 } else { 0.5 };
            picture.fill_rect(x, y + r, w, 1, self.map.at(f));
        }
        let frame: Rgb = TEXT;
        picture.fill_rect(x - 1, y - 1, w + 2, 1, frame);
        picture.fill_rect(x - 1, y + h, w + 2, 1, frame);
        picture.fill_rect(x - 1, y - 1, 1, h + 2, frame);
        picture.fill_rect(x + w, y - 1, 1, h + 2, frame);
        let z = zoom as i64;
        let values = ticks(self.range, 6);
        for &v in &values {
            let row = bar_row(bar, self.range.fraction(v));
            picture.fill_rect(x + w, row, 4 * z, z.max(1), frame);
            let label = tick_label(v, &values);
            picture.draw_text(x + w + 6 * z, row - 4 * z, &label, zoom, TEXT);
        }
        let line = 11 * z;
        picture.draw_text(x, y - 2 * line - 4 * z, &self.title, zoom, TEXT);
        picture.draw_text(x, y - line - 4 * z, &format!("({})", self.unit), zoom, TEXT);
        if self.no_data {
            let top = y + h + 4 * z + 6;
            picture.fill_rect(x, top, w, w.min(10 * z), NO_DATA);
            picture.draw_text(x + w + 6 * z, top + (w.min(10 * z) - 8 * z) / 2, "no data", zoom, TEXT);
        }
    }

    /// Width in pixels the bar needs to its right for its tick labels at `zoom`.
    pub fn label_width(&self, zoom: u32) -> i64 {
        let values = ticks(self.range, 6);
        let widest = values.iter().map(|&v| text_width(&tick_label(v, &values), zoom)).max().unwrap_or(0);
        widest.max(text_width("no data", zoom)) + 6 * zoom as i64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        // Span 0.78: step 0.1 would give 7.8 intervals, 0.2 gives 3.9.
        let t = ticks(ValueRange { lo: 0.63, hi: 1.41 }, 6);
        let want = [0.8, 1.0, 1.2, 1.4];
        assert_eq!(t.len(), want.len());
        assert!(t.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12));
        assert_eq!(ticks(ValueRange { lo: -3.0, hi: 3.0 }, 6), vec![-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0]);
        assert_eq!(tick_label(1.0, &[0.8, 1.0]), "1.0");
        assert_eq!(tick_label(-0.0, &[-2.0, 0.0]), "0");
        assert_eq!(tick_label(0.005, &[0.005, 0.01]), "0.005");
    }
}
