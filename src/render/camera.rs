//! Orthographic cameras: the four views of the atlas and the projection that fits a scene's
//! bounding box into a rectangle of the picture.

use crate::core::vector::{cross, dot, normalize};

/// Where the atlas is seen from. Axes are the mesh's physical (x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// From the (+x, +y, +z) octant towards the centre, z up.
    Iso,
    /// Along −x (from +x), y to the right, z up.
    X,
    /// Along −y (from +y), −x to the right, z up.
    Y,
    /// Along −z (from +z, looking down), x to the right, y up.
    Z,
}

impl View {
    /// Parses `iso`, `x`, `y` or `z`.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "iso" => View::Iso,
            "x" => View::X,
            "y" => View::Y,
            "z" => View::Z,
            _ => return None,
        })
    }

    /// Unit viewing direction (from the camera into the scene) and the up hint.
    fn direction_and_up(self) -> ([f64; 3], [f64; 3]) {
        match self {
            View::Iso => (normalize([-1.0, -1.0, -1.0]), [0.0, 0.0, 1.0]),
            View::X => ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            View::Y => ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0]),
            View::Z => ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        }
    }
}

/// An axis-aligned rectangle of pixels: columns `x..x + width`, rows `y..y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// First column, pixels from the left.
    pub x: u32,
    /// First row, pixels from the top.
    pub y: u32,
    /// Number of columns.
    pub width: u32,
    /// Number of rows.
    pub height: u32,
}

/// An orthographic camera: a point `p` goes to pixel coordinates
/// `(cx + s·(p − o)·right, cy − s·(p − o)·up)` (rows grow downwards) at depth `(p − o)·forward`
/// (larger is farther).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Unit viewing direction (depth grows along it).
    pub forward: [f64; 3],
    /// Unit direction of growing pixel columns.
    pub right: [f64; 3],
    /// Unit direction of decreasing pixel rows.
    pub up: [f64; 3],
    /// World point at the centre of the fitted rectangle.
    pub origin: [f64; 3],
    /// Pixels per length unit.
    pub scale: f64,
    /// Pixel coordinates of `origin`.
    pub centre: [f64; 2],
}

/// Share of the rectangle the scene's projected bounding box fills along its tighter axis.
const FILL: f64 = 0.9;

impl Camera {
    /// The camera of `view` that fits the projected bounding box of `points` into `rect`,
    /// centred, filling [`FILL`] of it along the tighter axis. Empty input gives a unit scene.
    pub fn fit(view: View, points: &[[f64; 3]], rect: Rect) -> Self {
        let (forward, up_hint) = view.direction_and_up();
        let right = normalize(cross(forward, up_hint));
        let up = cross(right, forward);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let mut depth = (f64::INFINITY, f64::NEG_INFINITY);
        for &p in points {
            let uv = [dot(p, right), dot(p, up)];
            for k in 0..2 {
                lo[k] = lo[k].min(uv[k]);
                hi[k] = hi[k].max(uv[k]);
            }
            let d = dot(p, forward);
            depth = (depth.0.min(d), depth.1.max(d));
        }
        if points.is_empty() {
            (lo, hi, depth) = ([-0.5; 2], [0.5; 2], (0.0, 0.0));
        }
        let extent = [(hi[0] - lo[0]).max(1e-12), (hi[1] - lo[1]).max(1e-12)];
        let scale = FILL * (rect.width as f64 / extent[0]).min(rect.height as f64 / extent[1]);
        let (u, v, d) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (depth.0 + depth.1));
        let origin = [0, 1, 2].map(|k| u * right[k] + v * up[k] + d * forward[k]);
        let centre = [rect.x as f64 + 0.5 * rect.width as f64, rect.y as f64 + 0.5 * rect.height as f64];
        Self { forward, right, up, origin, scale, centre }
    }

    /// Pixel coordinates (column, row; continuous, pixel `(i, j)` covers `[i, i+1) × [j, j+1)`)
    /// and depth of a world point.
    pub fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let q = [p[0] - self.origin[0], p[1] - self.origin[1], p[2] - self.origin[2]];
        [
            self.centre[0] + self.scale * dot(q, self.right),
            self.centre[1] - self.scale * dot(q, self.up),
            dot(q, self.forward),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_right_handed_and_fit_the_box() {
        for view in [View::Iso, View::X, View::Y, View::Z] {
            let rect = Rect { x: 10, y: 20, width: 200, height: 100 };
            let cam = Camera::fit(view, &[[0.0, 0.0, 0.0], [4.0, 2.0, 1.0]], rect);
            let c = cross(cam.right, cam.up);
            for k in 0..3 {
                assert!((c[k] + cam.forward[k]).abs() < 1e-12, "{view:?}: right × up = −forward");
            }
            let mid = cam.project([2.0, 1.0, 0.5]);
            assert!((mid[0] - 110.0).abs() < 1e-9 && (mid[1] - 70.0).abs() < 1e-9);
        }
        // Along z: x (extent 4) to the right, y (extent 2) up; 0.9 × min(200/4, 100/2) = 45 px per unit.
        let cam = Camera::fit(View::Z, &[[0.0, 0.0, 0.0], [4.0, 2.0, 1.0]], Rect { x: 0, y: 0, width: 200, height: 100 });
        assert!((cam.scale - 45.0).abs() < 1e-12);
        let a = cam.project([0.0, 0.0, 0.0]);
        let b = cam.project([4.0, 2.0, 0.0]);
        assert!((b[0] - a[0] - 180.0).abs() < 1e-9 && (a[1] - b[1] - 90.0).abs() < 1e-9);
        assert!(cam.project([0.0, 0.0, 1.0])[2] < cam.project([0.0, 0.0, 0.0])[2], "higher z is nearer when looking down");
    }
}
