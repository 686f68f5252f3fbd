//! Coarse-graining (particle upscaling) of contact laws, reference §9.
//!
//! Rule (Feng & Owen 2014 exact scaling with stresses unchanged): when every length grows by
//! the factor k, forces must grow by k² so that stresses, and with them the bulk response,
//! stay the same. Hertz–Mindlin, restitution, μ, μ_r, the yield strength of the hysteretic
//! part (K1 = 5 R* Y ∝ k) and linear cohesion (F = k_coh A ∝ k²) already do, so their
//! parameters are unchanged; the JKR pull-off ∝ γ R* needs γ ∝ k. Bonds: see
//! `ParallelBond::coarse_grained` in `crate::bond` (S ∝ 1/k, strengths unchanged).
//!
//! Invariant kept for cohesion: the ratio of cohesive to contact (elastic) forces, i.e. the
//! cohesive stress. Gravity is not scaled by the engine, so the cohesive Bond number
//! F_coh/(m g) falls as 1/k and coarse grains behave less cohesively under their own weight;
//! scale the energy density or surface energy by a further k yourself to hold it instead.

use super::{CohesionModel, ContactLaw};

impl ContactLaw {
    /// The law for particles `factor` times larger (k ≥ 1 coarse-grains): JKR surface energy
    /// × k, everything else (E, e, μ, μ_r, yield strength, cohesion energy density, the
    /// hysteretic factors) unchanged; materials need no change.
    pub fn coarse_grained(&self, factor: f64) -> ContactLaw {
        let mut law = *self;
        if let CohesionModel::Jkr(j) = &mut law.cohesion {
            j.surface_energy *= factor;
        }
        law
    }
}
