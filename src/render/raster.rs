//! Scan conversion into a picture with a depth buffer: opaque triangles (depth-tested and
//! written), translucent triangles (depth-tested against the opaque surfaces, blended, not
//! written) and thick segments for glyphs.
//!
//! A pixel is covered when its centre lies inside the triangle; a centre exactly on an edge
//! belongs to one side only (a fixed rule on the edge's direction), so two triangles sharing an
//! edge never both blend into the same pixel.

use super::camera::Rect;
use super::colour::{Rgb, blend, shade};
use super::picture::Picture;

/// A picture being drawn, with one depth per pixel (∞ where nothing opaque was drawn).
#[derive(Debug, Clone)]
pub struct Canvas {
    /// The picture drawn so far.
    pub picture: Picture,
    depth: Vec<f64>,
    /// Drawing is clipped to this rectangle.
    clip: Rect,
}

/// How a triangle's colour enters the pixels it covers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Paint {
    /// Replaces the pixel and its depth where nearer than what is there.
    Opaque,
    /// Glass: blended where nearer than the opaque surface, depth unchanged, with weight
    /// `face + (edge − face)(1 − |cos φ|)` — more transparent where seen face-on, more opaque
    /// where seen edge-on, so that outlines read.
    Translucent {
        /// Opacity where the triangle is seen face-on, in `[0, 1]`.
        face: f64,
        /// Opacity where the triangle is seen edge-on, in `[0, 1]`.
        edge: f64,
    },
}

/// `(b − a) × (p − a)`: positive when `p` is to one side of the directed edge `a → b`.
fn edge(a: [f64; 3], b: [f64; 3], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Whether a pixel centre exactly on the directed edge `a → b` counts as inside. Reversing the
/// edge flips the answer, so of two triangles sharing an edge exactly one takes the pixel.
fn owns_ties(a: [f64; 3], b: [f64; 3]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    dy > 0.0 || (dy == 0.0 && dx < 0.0)
}

impl Canvas {
    /// A canvas over `picture`, drawing only inside `clip`.
    pub fn new(picture: Picture, clip: Rect) -> Self {
        let n = picture.pixels.len();
        Self { picture, depth: vec![f64::INFINITY; n], clip }
    }

    /// Depth of the nearest opaque surface at a pixel (∞ if none).
    pub fn depth_at(&self, x: u32, y: u32) -> f64 {
        self.depth[y as usize * self.picture.width as usize + x as usize]
    }

    /// Fills the triangle of projected vertices `[column, row, depth]` with `colour`, shaded
    /// (see [`shade`]) by the cosine between surface normal and viewing direction, given at
    /// the corners and interpolated linearly across the triangle (Gouraud).
    pub fn triangle(&mut self, v: [[f64; 3]; 3], colour: Rgb, cos_to_view: [f64; 3], paint: Paint) {
        let [a, mut b, mut c] = v;
        let [ca, mut cb, mut cc] = cos_to_view.map(f64::abs);
        let mut area = edge(a, b, [c[0], c[1]]);
        if !(area.abs() > 0.0) {
            return;
        }
        if area < 0.0 {
            std::mem::swap(&mut b, &mut c);
            std::mem::swap(&mut cb, &mut cc);
            area = -area;
        }
        let clip = self.clip;
        let x0 = (a[0].min(b[0]).min(c[0]).floor() as i64).max(clip.x as i64);
        let x1 = (a[0].max(b[0]).max(c[0]).ceil() as i64).min((clip.x + clip.width) as i64 - 1);
        let y0 = (a[1].min(b[1]).min(c[1]).floor() as i64).max(clip.y as i64);
        let y1 = (a[1].max(b[1]).max(c[1]).ceil() as i64).min((clip.y + clip.height) as i64 - 1);
        let edges = [(b, c), (c, a), (a, b)];
        let ties = edges.map(|(p, q)| owns_ties(p, q));
        let width = self.picture.width as usize;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = [x as f64 + 0.5, y as f64 + 0.5];
                let w = edges.map(|(p0, p1)| edge(p0, p1, p));
                if !(0..3).all(|k| w[k] > 0.0 || (w[k] == 0.0 && ties[k])) {
                    continue;
                }
                let z = (w[0] * a[2] + w[1] * b[2] + w[2] * c[2]) / area;
                let i = y as usize * width + x as usize;
                if z >= self.depth[i] {
                    continue;
                }
                let cos = ((w[0] * ca + w[1] * cb + w[2] * cc) / area).min(1.0);
                let shaded = shade(colour, cos);
                match paint {
                    Paint::Opaque => {
                        self.depth[i] = z;
                        self.picture.pixels[i] = shaded;
                    }
                    Paint::Translucent { face, edge } => {
                        let alpha = face + (edge - face) * (1.0 - cos);
                        self.picture.pixels[i] = blend(self.picture.pixels[i], shaded, alpha);
                    }
                }
            }
        }
    }

    /// A segment of the given half-width in pixels with round ends, from `a` to `b` (projected
    /// `[column, row, depth]`), drawn over everything (glyphs are drawn last, farthest first).
    pub fn segment(&mut self, a: [f64; 3], b: [f64; 3], half_width: f64, colour: Rgb) {
        let clip = self.clip;
        let x0 = ((a[0].min(b[0]) - half_width).floor() as i64).max(clip.x as i64);
        let x1 = ((a[0].max(b[0]) + half_width).ceil() as i64).min((clip.x + clip.width) as i64 - 1);
        let y0 = ((a[1].min(b[1]) - half_width).floor() as i64).max(clip.y as i64);
        let y1 = ((a[1].max(b[1]) + half_width).ceil() as i64).min((clip.y + clip.height) as i64 - 1);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = [x as f64 + 0.5 - a[0], y as f64 + 0.5 - a[1]];
                let t = if len2 > 0.0 { ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let q = [p[0] - t * d[0], p[1] - t * d[1]];
                if q[0] * q[0] + q[1] * q[1] <= half_width * half_width {
                    self.picture.set(x, y, colour);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn canvas(w: u32, h: u32) -> Canvas {
        Canvas::new(Picture::filled(w, h, [0, 0, 0]), Rect { x: 0, y: 0, width: w, height: h })
    }

    #[test]
    fn a_square_of_two_triangles_covers_each_pixel_once() {
        let mut c = canvas(10, 10);
        // Corners on pixel boundaries, diagonal through pixel centres: ties decide.
        let q = [[2.0, 2.0, 1.0], [8.0, 2.0, 1.0], [8.0, 8.0, 1.0], [2.0, 8.0, 1.0]];
        let glass = Paint::Translucent { face: 0.5, edge: 0.5 };
        c.triangle([q[0], q[1], q[2]], [200, 0, 0], [1.0; 3], glass);
        c.triangle([q[0], q[2], q[3]], [200, 0, 0], [1.0; 3], glass);
        let count = |c: &Canvas, v: Rgb| c.picture.pixels.iter().filter(|&&p| p == v).count();
        assert_eq!(count(&c, [100, 0, 0]), 36, "6 × 6 pixels blended exactly once");
        assert_eq!(count(&c, [0, 0, 0]), 64);
    }

    #[test]
    fn nearer_opaque_wins_and_hides_translucent_behind_it() {
        let mut c = canvas(8, 8);
        let tri = |z: f64| [[0.0, 0.0, z], [8.0, 0.0, z], [0.0, 8.0, z]];
        let glass = Paint::Translucent { face: 0.5, edge: 1.0 };
        c.triangle(tri(2.0), [0, 200, 0], [1.0; 3], Paint::Opaque);
        c.triangle(tri(5.0), [200, 0, 0], [1.0; 3], Paint::Opaque);
        c.triangle(tri(3.0), [0, 0, 200], [-1.0; 3], glass);
        assert_eq!(c.picture.get(1, 1), [0, 200, 0]);
        assert_eq!(c.depth_at(1, 1), 2.0);
        c.triangle(tri(1.0), [0, 0, 200], [-1.0; 3], glass);
        assert_eq!(c.picture.get(1, 1), [0, 100, 100]);
        // Seen edge-on, glass is opaque at its edge weight and dimmed to the ambient share.
        c.triangle(tri(0.5), [0, 0, 200], [0.0; 3], glass);
        assert_eq!(c.picture.get(1, 1), [0, 0, 70]);
        assert_eq!(c.picture.get(7, 7), [0, 0, 0], "outside the triangle");
    }

    #[test]
    fn shading_is_interpolated_between_corners() {
        let mut c = canvas(40, 4);
        // Cosine 1 at x = 0, 0 at x = 40: at the centre of column 19 (x = 19.5) it is 0.5125.
        c.triangle([[0.0, 0.0, 1.0], [40.0, 0.0, 1.0], [0.0, 400.0, 1.0]], [200, 200, 200], [1.0, 0.0, 1.0], Paint::Opaque);
        // The corner with cosine 0 has barycentric weight x / 40 everywhere (the other two share x = 0).
        let k = crate::render::colour::AMBIENT + (1.0 - crate::render::colour::AMBIENT) * (1.0 - 19.5 / 40.0);
        assert_eq!(c.picture.get(19, 0)[0], (200.0 * k).round() as u8);
    }

    #[test]
    fn segments_are_capsules() {
        let mut c = canvas(20, 20);
        c.segment([5.0, 10.0, 0.0], [15.0, 10.0, 0.0], 2.0, [9, 9, 9]);
        assert_eq!(c.picture.get(10, 9), [9, 9, 9]);
        assert_eq!(c.picture.get(10, 13), [0, 0, 0]);
        assert_eq!(c.picture.get(16, 10), [9, 9, 9], "round cap");
        assert_eq!(c.picture.get(18, 10), [0, 0, 0]);
    }
}
