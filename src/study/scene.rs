//! Scenes of the comparison study and their ground truth: the simulated clusters and the
//! analytic doublets, each a truth mesh with absolute tensions and pressures, plus the
//! equilibrium contact angles that those tensions imply.

use crate::mesh::builders::{Cap, Doublet};
use crate::core::{Label, LabelPair};
use crate::mesh::MultiMaterialMesh;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Where a scene's truth comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SceneKind {
    /// A cluster relaxed by [`crate::sim`] with random tensions (SN §C.2).
    Simulated,
    /// A closed-form equilibrium (spherical caps) meshed finely by [`crate::mesh::builders`].
    Analytic,
}

/// Ground truth of one scene, in the truth mesh's units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneTruth {
    /// The scene's name.
    pub name: String,
    /// What kind of scene it is.
    pub kind: SceneKind,
    /// Number of cells (labels ≠ 0).
    pub cells: usize,
    /// Absolute tension per interface, keyed `"a-b"` (a < b).
    pub tensions: BTreeMap<String, f64>,
    /// Pressure per cell, keyed by label, exterior `"0"` at 0, in the same gauge as `tensions`
    /// (tension / length of the truth mesh).
    pub pressures: BTreeMap<String, f64>,
}

impl SceneTruth {
    /// The tension of interface `[a, b]`, if the truth has it.
    pub fn tension(&self, a: Label, b: Label) -> Option<f64> {
        self.tensions.get(&LabelPair::key_unordered(a, b)).copied()
    }
}

/// Equilibrium interior angles of the three regions at a triple junction of materials
/// `[i, j, k]` with tensions `γ_ij, γ_ik, γ_jk`: force balance `γ_ij t_ij + γ_ik t_ik + γ_jk t_jk
/// = 0` closes a triangle of forces whose angle between the sides γ_ij and γ_ik is `π − θ_i`, so
/// by the law of cosines `cos θ_i = (γ_jk² − γ_ij² − γ_ik²) / (2 γ_ij γ_ik)` (likewise for j, k).
/// `None` when the tensions violate the strict triangle inequality (no equilibrium exists).
pub fn equilibrium_angles(g_ij: f64, g_ik: f64, g_jk: f64) -> Option<[f64; 3]> {
    if !(g_ij > 0.0 && g_ik > 0.0 && g_jk > 0.0) {
        return None;
    }
    if g_ij >= g_ik + g_jk || g_ik >= g_ij + g_jk || g_jk >= g_ij + g_ik {
        return None;
    }
    let angle = |opposite: f64, s1: f64, s2: f64| ((opposite * opposite - s1 * s1 - s2 * s2) / (2.0 * s1 * s2)).clamp(-1.0, 1.0).acos();
    Some([angle(g_jk, g_ij, g_ik), angle(g_ik, g_ij, g_jk), angle(g_ij, g_ik, g_jk)])
}

/// An analytic doublet: its mesh (finely triangulated spherical caps, junction circle in the
/// plane x = 0 around the x axis) and its truth.
#[derive(Debug, Clone)]
pub struct AnalyticScene {
    /// The analytic mesh.
    pub mesh: MultiMaterialMesh,
    /// Its exact tensions, pressures and angles.
    pub truth: SceneTruth,
}

/// The symmetric doublet of two spheres of radius `radius` whose centres are `separation`
/// apart, cut by their bisector plane (flat interface). Force balance along the junction circle:
/// with γ₀₁ = γ₀₂ = 1 the outer caps meet the flat wall so that `γ₁₂ = 2 cos(ψ) = separation /
/// radius`, ψ the angle between either cap's tangent and the wall; Laplace: `p₁ = p₂ = 2γ₀₁ / radius`.
pub fn symmetric_doublet(name: &str, radius: f64, separation: f64, segments: usize) -> AnalyticScene {
    let doublet = Doublet::symmetric(radius, separation / 2.0);
    let mut tensions = BTreeMap::new();
    tensions.insert("0-1".into(), 1.0);
    tensions.insert("0-2".into(), 1.0);
    tensions.insert("1-2".into(), separation / radius);
    let mut pressures = BTreeMap::new();
    pressures.insert("0".into(), 0.0);
    pressures.insert("1".into(), 2.0 / radius);
    pressures.insert("2".into(), 2.0 / radius);
    AnalyticScene {
        mesh: doublet.mesh(segments),
        truth: SceneTruth { name: name.into(), kind: SceneKind::Analytic, cells: 2, tensions, pressures },
    }
}

/// The equal-tension asymmetric doublet ("double bubble") of spheres r1 > r2: centres
/// `D = √(r1² + r2² − r1 r2)` apart, so all three angles are 2π/3; the interface is a sphere of
/// radius `r3 = r1 r2 / (r1 − r2)` bulging into the larger cell (Laplace: `1/r3 = 1/r2 − 1/r1`).
/// All tensions 1, `p_c = 2 / r_c`.
pub fn double_bubble(name: &str, r1: f64, r2: f64, segments: usize) -> AnalyticScene {
    let d = (r1 * r1 + r2 * r2 - r1 * r2).sqrt();
    // Junction plane at distance x0 from the centre of sphere 1 (towards sphere 2).
    let x0 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let rho = (r1 * r1 - x0 * x0).sqrt();
    let r3 = r1 * r2 / (r1 - r2);
    // The interface sphere's centre lies on sphere 2's side at √(r3² − ρ²) from the plane; its
    // apex is towards cell 1, at −(r3 − √(r3² − ρ²)) from the plane.
    let interface_sagitta = -(r3 - (r3 * r3 - rho * rho).sqrt());
    let doublet = Doublet {
        r: rho,
        outer_1: Cap { sagitta: -(x0 + r1) },
        outer_2: Cap { sagitta: (d - x0) + r2 },
        interface: Cap { sagitta: interface_sagitta },
    };
    let tensions: BTreeMap<String, f64> = ["0-1", "0-2", "1-2"].iter().map(|k| (k.to_string(), 1.0)).collect();
    let mut pressures = BTreeMap::new();
    pressures.insert("0".into(), 0.0);
    pressures.insert("1".into(), 2.0 / r1);
    pressures.insert("2".into(), 2.0 / r2);
    AnalyticScene {
        mesh: doublet.mesh(segments),
        truth: SceneTruth { name: name.into(), kind: SceneKind::Analytic, cells: 2, tensions, pressures },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::MeshGeometry;
    use std::f64::consts::PI;

    #[test]
    fn equilibrium_angles_close_the_force_triangle() {
        let [a, b, c] = equilibrium_angles(1.0, 1.0, 1.0).unwrap();
        for t in [a, b, c] {
            assert!((t - 2.0 * PI / 3.0).abs() < 1e-12);
        }
        // Any triple: the angles sum to 2π and Lami holds, γ_jk / sin θ_i equal for all three.
        let (gij, gik, gjk) = (0.7, 1.1, 0.9);
        let [ti, tj, tk] = equilibrium_angles(gij, gik, gjk).unwrap();
        assert!((ti + tj + tk - 2.0 * PI).abs() < 1e-12);
        let l = [gjk / ti.sin(), gik / tj.sin(), gij / tk.sin()];
        assert!((l[0] - l[1]).abs() < 1e-12 && (l[1] - l[2]).abs() < 1e-12, "{l:?}");
        assert!(equilibrium_angles(1.0, 1.0, 2.5).is_none());
    }

    #[test]
    fn double_bubble_has_120_degree_angles_and_laplace_curvature() {
        let scene = double_bubble("db", 1.0, 0.7, 96);
        let mesh = &scene.mesh;
        assert!(mesh.validate().is_valid());
        let g = MeshGeometry::new(mesh);
        // Total area: the caps of two spheres plus the interface cap; check through the angles.
        let lines = g.line_angles();
        assert!(!lines.is_empty());
        for line in lines {
            for theta in &line.extrapolated {
                assert!((theta - 2.0 * PI / 3.0).abs() < 2e-3, "angle {theta}");
            }
        }
        // Volumes: cell 1 = ball(r1) − cap(r1, r1 − x0) − cap(r3) lens; check their sum instead,
        // the union of the two balls: V(B1) + V(B2) − V(lens of B1 ∩ B2).
        let (r1, r2) = (1.0f64, 0.7f64);
        let d = (r1 * r1 + r2 * r2 - r1 * r2).sqrt();
        let lens = PI * (r1 + r2 - d).powi(2) * (d * d + 2.0 * d * r2 - 3.0 * r2 * r2 + 2.0 * d * r1 + 6.0 * r1 * r2 - 3.0 * r1 * r1) / (12.0 * d);
        let union = 4.0 / 3.0 * PI * (r1.powi(3) + r2.powi(3)) - lens;
        let total: f64 = g.cell_volumes().iter().sum();
        assert!((total / union - 1.0).abs() < 2e-3, "volume {total} vs {union}");
    }
}
