//! The case table of the extreme suite: every named scene — its tensions, interface direction,
//! whether it has an analytic mesh, the image variant it is rasterised with, whether the quick
//! (CI) subset runs it — and the two inversions that choose a case's geometry (the tension for a
//! contact angle, the interface direction for a volume ratio).

use std::f64::consts::PI;

use crate::core::Label;
use crate::mesh::builders::Doublet;

/// How a case's image is derived from the clean rasterisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Variant {
    Clean,
    /// z spacing this many times the x/y spacing.
    Anisotropic(f64),
    /// The box's +x face cuts cell 2 this fraction of the way from its apex to the junction plane.
    BorderCut(f64),
    /// Cell `label`'s mask grown by `voxels` (6-connected steps) into its neighbours.
    Dilate {
        label: Label,
        voxels: usize,
    },
    /// Cell `label`'s mask shrunk by `voxels`; freed voxels take the commonest neighbour label.
    Erode {
        label: Label,
        voxels: usize,
    },
    /// Each boundary voxel takes a random differing neighbour's label with this probability.
    Flip(f64),
}

/// A case specification.
pub(super) struct Spec {
    pub(super) name: &'static str,
    pub(super) description: String,
    /// `[γ_01, γ_02, γ_12]`.
    pub(super) gammas: [f64; 3],
    /// Interface departure direction (see [`Doublet::from_tensions`]).
    pub(super) direction: f64,
    pub(super) analytic: bool,
    pub(super) variant: Option<Variant>,
    pub(super) quick: bool,
}

/// Symmetric doublet tension `γ_12 = 2 cos(ψ/2)` for medium contact angle `ψ` (γ_01 = γ_02 = 1).
fn gamma_for_contact(psi_deg: f64) -> f64 {
    (2.0 * (psi_deg.to_radians() / 2.0).cos()).max(0.0)
}

/// The interface direction giving volume ratio `V_1/V_2 = ratio` (bisection; `V_1/V_2` grows as
/// the interface turns from pointing at −x to pointing at +x).
fn direction_for_volume_ratio(gammas: [f64; 3], ratio: f64) -> Option<f64> {
    let f = |a: f64| {
        Doublet::from_tensions(1.0, gammas, a).map(|d| {
            let (v1, v2) = d.volumes();
            (v1 / v2).ln() - ratio.ln()
        })
    };
    // Directions near −π/2 are valid for any admissible tensions; walk outwards to the limits.
    let (mut lo, mut hi) = (-PI / 2.0, -PI / 2.0);
    let step = 1e-3;
    while f(lo - step).is_some() && lo > -PI {
        lo -= step;
    }
    while f(hi + step).is_some() && hi < 0.0 {
        hi += step;
    }
    // V_1/V_2 increases with the direction angle towards +x (the interface bulges into 2).
    let (mut a, mut b) = (lo, hi);
    let (fa, fb) = (f(a)?, f(b)?);
    if fa.signum() == fb.signum() {
        return None;
    }
    let increasing = fb > fa;
    for _ in 0..80 {
        let m = 0.5 * (a + b);
        let fm = f(m)?;
        if (fm > 0.0) == increasing {
            b = m;
        } else {
            a = m;
        }
    }
    Some(0.5 * (a + b))
}

pub(super) fn specs() -> Vec<Spec> {
    let flat = -PI / 2.0;
    let equal = [1.0, 1.0, 1.0];
    let mut v = vec![
        Spec {
            name: "doublet",
            description: "symmetric doublet, equal tensions (ψ = 120°): one triple line only, 3 unknowns".into(),
            gammas: equal,
            direction: flat,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: true,
        },
        Spec {
            name: "ratio-1-10",
            description: "symmetric doublet, γ_12 : γ_01 = 1 : 10 (ψ = 174.27°)".into(),
            gammas: [1.0, 1.0, 0.1],
            direction: flat,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: true,
        },
        Spec {
            name: "ratio-1-20",
            description: "symmetric doublet, γ_12 : γ_01 = 1 : 20 (ψ = 177.13°)".into(),
            gammas: [1.0, 1.0, 0.05],
            direction: flat,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: false,
        },
    ];
    // A stiff cortex: γ_01 : γ_02 = 1 : 10 (γ_12 = 10), equal volumes.
    let stiff = [1.0, 10.0, 10.0];
    if let Some(direction) = direction_for_volume_ratio(stiff, 1.0) {
        v.push(Spec {
            name: "stiff-cell-1-10",
            description: "asymmetric doublet, γ_01 : γ_02 : γ_12 = 1 : 10 : 10, equal volumes (cell 2 nearly spherical, θ_2 = 174.27°)".into(),
            gammas: stiff,
            direction,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: false,
        });
    }
    if let Some(direction) = direction_for_volume_ratio(equal, 50.0) {
        v.push(Spec {
            name: "small-cell-50x",
            description: "equal tensions, cell 2 with 1/50 of cell 1's volume (curved interface, 120° angles)".into(),
            gammas: equal,
            direction,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: true,
        });
    }
    if let Some(direction) = direction_for_volume_ratio(equal, 1.1) {
        v.push(Spec {
            name: "near-flat-interface",
            description: "equal tensions, V_1/V_2 = 1.1: interface radius ≈ 30× the cells'".into(),
            gammas: equal,
            direction,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: false,
        });
    }
    v.extend([
        Spec {
            name: "contact-near-0",
            description: format!("symmetric doublet, ψ = 20° (γ_12 = {:.4}): cells barely touching, cell angles 170°", gamma_for_contact(20.0)),
            gammas: [1.0, 1.0, gamma_for_contact(20.0)],
            direction: flat,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: false,
        },
        Spec {
            name: "contact-near-180",
            description: format!("symmetric doublet, ψ = 179° (γ_12 = {:.4})", gamma_for_contact(179.0)),
            gammas: [1.0, 1.0, gamma_for_contact(179.0)],
            direction: flat,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: false,
        },
        Spec {
            name: "contact-180",
            description: "a sphere split by a flat wall: ψ = 180°, γ_12 = 0 — Lami and Lami-log must refuse (1/sin θ, ln sin θ unbounded)".into(),
            gammas: [1.0, 1.0, 0.0],
            direction: flat,
            analytic: true,
            variant: Some(Variant::Clean),
            quick: true,
        },
        Spec {
            name: "border-cut",
            description: "equal-tension doublet shifted so that the image's +x face cuts cell 2 halfway to the junction".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::BorderCut(0.5)),
            quick: true,
        },
        Spec {
            name: "anisotropic-z2",
            description: "equal-tension doublet, z spacing 2× x/y".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Anisotropic(2.0)),
            quick: false,
        },
        Spec {
            name: "anisotropic-z3.5",
            description: "equal-tension doublet, z spacing 3.5× x/y".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Anisotropic(3.5)),
            quick: true,
        },
        Spec {
            name: "anisotropic-z5",
            description: "equal-tension doublet, z spacing 5× x/y".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Anisotropic(5.0)),
            quick: false,
        },
        Spec {
            name: "over-segmented-1vx",
            description: "equal-tension doublet, cell 1 eroded by 1 voxel (membrane drawn too thick on its side)".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Erode { label: 1, voxels: 1 }),
            quick: false,
        },
        Spec {
            name: "over-segmented-2vx",
            description: "equal-tension doublet, cell 1 eroded by 2 voxels".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Erode { label: 1, voxels: 2 }),
            quick: false,
        },
        Spec {
            name: "under-segmented-1vx",
            description: "equal-tension doublet, cell 1 dilated by 1 voxel (membrane missed: cell 1 overruns)".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Dilate { label: 1, voxels: 1 }),
            quick: false,
        },
        Spec {
            name: "under-segmented-2vx",
            description: "equal-tension doublet, cell 1 dilated by 2 voxels (membrane missed: cell 1 overruns)".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Dilate { label: 1, voxels: 2 }),
            quick: true,
        },
        Spec {
            name: "boundary-flips",
            description: "equal-tension doublet, each boundary voxel takes a neighbour's label with probability 0.3 (seeded)".into(),
            gammas: equal,
            direction: flat,
            analytic: false,
            variant: Some(Variant::Flip(0.3)),
            quick: true,
        },
    ]);
    v
}

/// Names of the cases run by `options.quick` (`true`) or by the full suite.
pub fn case_names(quick: bool) -> Vec<&'static str> {
    specs().into_iter().filter(|s| !quick || s.quick).map(|s| s.name).collect()
}
