//! Coarse-graining (particle upscaling) of contact laws, reference §9.
//!
//! Rule (Feng & Owen 2014 exact scaling with stresses unchanged): when every length grows by
//! the factor k, forces must grow by k² so that stresses, and with them the bulk response,
//! stay the same. Hertz–Mindlin, restitution, μ, μ_r, the yield strength of the hysteretic
//! part (K1 = 5 R* Y ∝ k) and linear cohesion (F = k_coh A ∝ k²) already do, so their
//! parameters are unchanged; the JKR pull-off ∝ γ R* needs γ ∝ k. Bonds: see
//! `ParallelBond::coarse_grained` in `crate::bond` (S ∝ 1/k, strengths unchanged).
//!
//! The hysteretic part's dashpot −2 ζ √(m* K) v_n is the exception: its coefficient goes as
//! √(k³ · k) = k², and in a dense flow at a given bulk strain rate the relative velocity of
//! neighbours goes as k, so at a fixed ζ its force would go as k³ and its stress as k. The rule
//! ζ / k keeps the viscous stress (docs/calibration/dashpot.md). The restitution-based damping
//! of Hertz–Mindlin keeps its e, as in LIGGGHTS and MercuryDPM: it stands for the energy lost
//! in an impact, whose velocity the tool sets, not the grain size.
//!
//! Invariant kept for cohesion: the ratio of cohesive to contact (elastic) forces, i.e. the
//! cohesive stress. Gravity is not scaled by the engine, so the cohesive Bond number
//! F_coh/(m g) falls as 1/k and coarse grains behave less cohesively under their own weight;
//! scale the energy density or surface energy by a further k yourself to hold it instead.

use super::{CohesionModel, ContactLaw, NormalModel};

impl ContactLaw {
    /// The law for particles `factor` times larger (k ≥ 1 coarse-grains): JKR surface energy
    /// × k, the hysteretic dashpot's ζ / k, everything else (E, e, μ, μ_r, yield strength,
    /// cohesion energy density, the hysteretic stiffness factor) unchanged; materials need no
    /// change.
    pub fn coarse_grained(&self, factor: f64) -> ContactLaw {
        let mut law = *self;
        if let NormalModel::Hysteretic(h) = &mut law.normal {
            h.damping_factor /= factor;
        }
        if let CohesionModel::Jkr(j) = &mut law.cohesion {
            j.surface_energy *= factor;
        }
        law
    }
}
