//! Line plots of values against the frame of a time series: panels stacked one above the other
//! on a shared x axis (the frame), each with its own y axis, title and unit, one line per series
//! in the colours of [`CATEGORICAL`] with a dot at every frame, and a legend beside the panel
//! (as many entries as fit, then "+N more"). Round ticks come from the colour bar's rule
//! (`legend::ticks`); the x ticks are whole frames. Same panels and size, same pixels.

use super::camera::Rect;
use super::colour::{BACKGROUND, CATEGORICAL, Rgb, TEXT, ValueRange};
use super::legend::{tick_label, ticks};
use super::picture::{Picture, text_width};
use super::raster::Canvas;

/// One series: its name in the legend and its `[x, y]` points in x order.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Legend entry, e.g. `"1-2"`.
    pub name: String,
    /// `[frame, value]` points, drawn joined in the order given; non-finite values are skipped.
    pub points: Vec<[f64; 2]>,
}

/// One panel: a quantity's lines over a common x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// The quantity, e.g. `"tension γ (yd)"`.
    pub title: String,
    /// Its unit, e.g. `"relative, mean 1"`.
    pub unit: String,
    /// The series, the `k`-th drawn in `CATEGORICAL[k mod 7]`.
    pub lines: Vec<Line>,
}

const ZOOM: u32 = 1;
/// Height of a line of 8×8 text with its spacing.
const TEXT_LINE: i64 = 12;
const LEFT: i64 = 72;
const RIGHT: i64 = 132;
const TOP: i64 = 2 * TEXT_LINE + 8;
const BOTTOM: i64 = 2 * TEXT_LINE + 12;
const GRID: Rgb = [228, 228, 232];

/// Where panel `k` of `n` draws its plot area in a `width × height` picture (the titles above it,
/// tick labels to its left, the legend to its right, the x axis below the last panel).
fn plot_area(k: usize, n: usize, width: u32, height: u32) -> Rect {
    let n = n.max(1) as i64;
    let slot = ((height as i64 - BOTTOM) / n).max(TOP + 8);
    let top = k as i64 * slot + TOP;
    Rect { x: LEFT as u32, y: top as u32, width: (width as i64 - LEFT - RIGHT).max(8) as u32, height: (slot - TOP - 8).max(8) as u32 }
}

/// The pixel `[column, row]` of `[x, y]` in `area` for the value ranges: `x_range.lo` at the
/// left edge, `x_range.hi` at the right, `y_range.lo` at the bottom, `y_range.hi` at the top.
fn to_pixel(area: Rect, x_range: ValueRange, y_range: ValueRange, p: [f64; 2]) -> [f64; 2] {
    let fx = x_range.fraction(p[0]);
    let fy = y_range.fraction(p[1]);
    [area.x as f64 + fx * area.width as f64, area.y as f64 + (1.0 - fy) * area.height as f64]
}

/// The range of `values` widened by 5 % of its span on both sides, so no point sits on the frame.
fn padded(values: impl IntoIterator<Item = f64>) -> Option<ValueRange> {
    let r = ValueRange::of(values)?;
    let pad = 0.05 * (r.hi - r.lo);
    Some(ValueRange { lo: r.lo - pad, hi: r.hi + pad })
}

/// The x range of all panels: the frames spanned, half a frame more on each side.
fn frame_range(panels: &[Panel]) -> ValueRange {
    let xs = panels.iter().flat_map(|p| p.lines.iter()).flat_map(|l| l.points.iter().map(|q| q[0]));
    match ValueRange::of(xs) {
        Some(r) if r.hi - r.lo >= 1.0 => ValueRange { lo: r.lo - 0.5, hi: r.hi + 0.5 },
        Some(r) => {
            let mid = 0.5 * (r.lo + r.hi);
            ValueRange { lo: mid - 1.0, hi: mid + 1.0 }
        }
        None => ValueRange { lo: -0.5, hi: 0.5 },
    }
}

fn frame_box(picture: &mut Picture, a: Rect) {
    let (x, y, w, h) = (a.x as i64, a.y as i64, a.width as i64, a.height as i64);
    picture.fill_rect(x - 1, y - 1, w + 2, 1, TEXT);
    picture.fill_rect(x - 1, y + h, w + 2, 1, TEXT);
    picture.fill_rect(x - 1, y - 1, 1, h + 2, TEXT);
    picture.fill_rect(x + w, y - 1, 1, h + 2, TEXT);
}

/// Draws `panels` into a `width × height` picture, x titled `x_title` (e.g. `"frame"`). A panel
/// without finite values shows its frame and the words "no series".
pub fn line_plot(panels: &[Panel], x_title: &str, width: u32, height: u32) -> Picture {
    let mut picture = Picture::filled(width, height, BACKGROUND);
    let x_range = frame_range(panels);
    let x_ticks: Vec<f64> = ticks(x_range, 10).into_iter().filter(|t| t.fract() == 0.0).collect();
    let z = ZOOM as i64;
    for (k, panel) in panels.iter().enumerate() {
        let area = plot_area(k, panels.len(), width, height);
        picture.draw_text(area.x as i64, area.y as i64 - 2 * TEXT_LINE - 2, &panel.title, ZOOM, TEXT);
        picture.draw_text(area.x as i64, area.y as i64 - TEXT_LINE - 2, &format!("({})", panel.unit), ZOOM, TEXT);
        let values = panel.lines.iter().flat_map(|l| l.points.iter().map(|p| p[1]));
        let Some(y_range) = padded(values) else {
            frame_box(&mut picture, area);
            picture.draw_text(area.x as i64 + 8, area.y as i64 + 8, "no series", ZOOM, TEXT);
            continue;
        };
        let y_ticks = ticks(y_range, 5);
        for &t in &y_ticks {
            let row = to_pixel(area, x_range, y_range, [x_range.lo, t])[1].round() as i64;
            picture.fill_rect(area.x as i64, row, area.width as i64, 1, GRID);
            picture.fill_rect(area.x as i64 - 4 * z, row, 4 * z, 1, TEXT);
            let label = tick_label(t, &y_ticks);
            picture.draw_text(area.x as i64 - 6 * z - text_width(&label, ZOOM), row - 4 * z, &label, ZOOM, TEXT);
        }
        for &t in &x_ticks {
            let col = to_pixel(area, x_range, y_range, [t, y_range.lo])[0].round() as i64;
            picture.fill_rect(col, area.y as i64, 1, area.height as i64, GRID);
            picture.fill_rect(col, (area.y + area.height) as i64, 1, 4 * z, TEXT);
        }
        frame_box(&mut picture, area);
        let mut canvas = Canvas::new(picture, area);
        for (n, line) in panel.lines.iter().enumerate() {
            let colour = CATEGORICAL[n % CATEGORICAL.len()];
            let pixels: Vec<[f64; 3]> = line
                .points
                .iter()
                .filter(|p| p[0].is_finite() && p[1].is_finite())
                .map(|&p| {
                    let [c, r] = to_pixel(area, x_range, y_range, p);
                    [c, r, 0.0]
                })
                .collect();
            for pair in pixels.windows(2) {
                canvas.segment(pair[0], pair[1], 0.8, colour);
            }
            for &p in &pixels {
                canvas.segment(p, p, 2.2, colour);
            }
        }
        picture = canvas.picture;
        draw_legend(&mut picture, panel, area);
    }
    if let Some(last) = panels.len().checked_sub(1) {
        let area = plot_area(last, panels.len(), width, height);
        let below = (area.y + area.height) as i64 + 6 * z;
        for &t in &x_ticks {
            let col = to_pixel(area, x_range, ValueRange { lo: 0.0, hi: 1.0 }, [t, 0.0])[0].round() as i64;
            let label = tick_label(t, &x_ticks);
            picture.draw_text(col - text_width(&label, ZOOM) / 2, below, &label, ZOOM, TEXT);
        }
        let centre = area.x as i64 + area.width as i64 / 2 - text_width(x_title, ZOOM) / 2;
        picture.draw_text(centre, below + TEXT_LINE + 2, x_title, ZOOM, TEXT);
    }
    picture
}

/// The legend to the right of `area`: a swatch and the name of each line, as many as fit.
fn draw_legend(picture: &mut Picture, panel: &Panel, area: Rect) {
    let x = (area.x + area.width) as i64 + 10;
    let rows = (area.height as i64 / TEXT_LINE).max(1) as usize;
    let shown = if panel.lines.len() > rows { rows - 1 } else { panel.lines.len() };
    for (n, line) in panel.lines.iter().take(shown).enumerate() {
        let y = area.y as i64 + n as i64 * TEXT_LINE;
        picture.fill_rect(x, y + 3, 12, 3, CATEGORICAL[n % CATEGORICAL.len()]);
        picture.draw_text(x + 16, y, &line.name, ZOOM, TEXT);
    }
    if shown < panel.lines.len() {
        let y = area.y as i64 + shown as i64 * TEXT_LINE;
        picture.draw_text(x, y, &format!("+{} more", panel.lines.len() - shown), ZOOM, TEXT);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(lines: Vec<Line>) -> Panel {
        Panel { title: "tension".into(), unit: "relative".into(), lines }
    }

    #[test]
    fn points_land_where_the_ranges_put_them() {
        // Two flat lines at y = 1 and y = 2 over frames 0..4.
        let flat = |name: &str, y: f64| Line { name: name.into(), points: (0..5).map(|f| [f as f64, y]).collect() };
        let panels = [panel(vec![flat("a", 1.0), flat("b", 2.0)])];
        let picture = line_plot(&panels, "frame", 400, 200);
        let area = plot_area(0, 1, 400, 200);
        // x spans frames −0.5..4.5; y spans 1..2 widened by 5 % of the span on each side.
        let (xr, yr) = (ValueRange { lo: -0.5, hi: 4.5 }, ValueRange { lo: 0.95, hi: 2.05 });
        for (y, colour) in [(1.0, CATEGORICAL[0]), (2.0, CATEGORICAL[1])] {
            // Halfway between frames 1 and 2: on the segment, away from the dots.
            let [c, r] = to_pixel(area, xr, yr, [1.5, y]);
            assert_eq!(picture.get(c as u32, r as u32), colour, "line at y = {y}");
        }
        // Between the two lines nothing is drawn but the background or a grid line.
        let [c, r] = to_pixel(area, xr, yr, [1.5, 1.5]);
        assert!([BACKGROUND, GRID].contains(&picture.get(c as u32, r as u32)));
        assert_eq!((picture.width, picture.height), (400, 200));
        assert_eq!(picture, line_plot(&panels, "frame", 400, 200), "deterministic");
    }

    #[test]
    fn a_panel_without_values_and_a_long_legend_are_drawn() {
        let many: Vec<Line> = (0..40).map(|k| Line { name: format!("{k}"), points: vec![[0.0, k as f64], [1.0, k as f64 + 0.5]] }).collect();
        let picture = line_plot(&[panel(many), panel(Vec::new())], "frame", 300, 240);
        let used = |c: Rgb| picture.pixels.contains(&c);
        assert!(CATEGORICAL.iter().all(|&c| used(c)), "every colour of the cycle is used by 40 lines");
    }
}
