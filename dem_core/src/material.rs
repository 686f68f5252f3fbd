//! Materials and the coefficients of material pairs.
//!
//! Elastic constants belong to a material; restitution and friction belong to a *pair* of
//! materials, as in EDEM and LIGGGHTS. A pair that is not listed explicitly is mixed from the
//! two materials' own coefficients by the arithmetic mean (documented rule; list the pair to
//! override it).

use serde::{Deserialize, Serialize};

/// Elastic and inertial properties of one material.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Name used by scene files and pair tables.
    pub name: String,
    /// Solid (particle) density, kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio.
    pub poisson_ratio: f64,
    /// A rigid material contributes nothing to the effective moduli (Chung & Ooi walls).
    #[serde(default)]
    pub rigid: bool,
    /// Yield strength, Pa (used by the hysteretic normal part; 0 when not needed).
    #[serde(default)]
    pub yield_strength: f64,
    /// Coefficients used when this material meets one it has no explicit pair entry with.
    #[serde(default)]
    pub defaults: PairCoefficients,
}

impl Material {
    /// An elastic material with default pair coefficients.
    pub fn new(name: &str, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> Self {
        Self {
            name: name.to_string(),
            density,
            youngs_modulus,
            poisson_ratio,
            rigid: false,
            yield_strength: 0.0,
            defaults: PairCoefficients::default(),
        }
    }

    /// Shear modulus G = E / (2 (1 + ν)).
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }

    /// 1/E contribution (1 − ν²)/E to the effective Young's modulus; zero for a rigid body.
    fn compliance_normal(&self) -> f64 {
        if self.rigid {
            0.0
        } else {
            (1.0 - self.poisson_ratio * self.poisson_ratio) / self.youngs_modulus
        }
    }

    /// Mindlin contribution (2 − ν)/G to the effective shear modulus; zero for a rigid body.
    fn compliance_shear(&self) -> f64 {
        if self.rigid {
            0.0
        } else {
            (2.0 - self.poisson_ratio) / self.shear_modulus()
        }
    }

    /// Checks that the constants are physical; the message names the field and the fix.
    pub fn validate(&self) -> Result<(), MaterialError> {
        let bad = |field: &'static str, value: f64, why: &'static str| MaterialError::Invalid {
            material: self.name.clone(),
            field,
            value,
            why,
        };
        if !(self.density.is_finite() && self.density > 0.0) {
            return Err(bad(
                "density",
                self.density,
                "must be a positive number of kg/m³",
            ));
        }
        if !(self.rigid || self.youngs_modulus.is_finite() && self.youngs_modulus > 0.0) {
            return Err(bad(
                "youngs_modulus",
                self.youngs_modulus,
                "must be a positive number of Pa (or set rigid = true)",
            ));
        }
        if !(self.poisson_ratio.is_finite()
            && self.poisson_ratio > -1.0
            && self.poisson_ratio < 0.5)
        {
            return Err(bad(
                "poisson_ratio",
                self.poisson_ratio,
                "must lie in (-1, 0.5)",
            ));
        }
        if !(self.yield_strength.is_finite() && self.yield_strength >= 0.0) {
            return Err(bad(
                "yield_strength",
                self.yield_strength,
                "must be >= 0 Pa",
            ));
        }
        self.defaults
            .validate()
            .map_err(|(field, value, why)| bad(field, value, why))
    }
}

/// Dimensionless coefficients of a material pair.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PairCoefficients {
    /// Coefficient of restitution, (0, 1].
    pub restitution: f64,
    /// Sliding (static) friction coefficient μ.
    pub friction: f64,
    /// Rolling friction coefficient μ_r.
    #[serde(default)]
    pub rolling_friction: f64,
    /// This pair's cohesion as a multiple of the contact law's (JKR surface energy, linear
    /// cohesion energy density), as EDEM sets cohesion per pair; 0 turns it off for the pair.
    /// A multiple rather than a value, so that coarse-graining and calibration scales reach
    /// every pair alike.
    #[serde(default = "unit", skip_serializing_if = "is_unit")]
    pub cohesion_scale: f64,
}

fn unit() -> f64 {
    1.0
}

fn is_unit(x: &f64) -> bool {
    *x == 1.0
}

impl Default for PairCoefficients {
    fn default() -> Self {
        Self {
            restitution: 0.5,
            friction: 0.5,
            rolling_friction: 0.0,
            cohesion_scale: 1.0,
        }
    }
}

impl PairCoefficients {
    fn validate(&self) -> Result<(), (&'static str, f64, &'static str)> {
        if !(self.restitution > 0.0 && self.restitution <= 1.0) {
            return Err(("restitution", self.restitution, "must lie in (0, 1]"));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(("friction", self.friction, "must be >= 0"));
        }
        if !(self.rolling_friction.is_finite() && self.rolling_friction >= 0.0) {
            return Err(("rolling_friction", self.rolling_friction, "must be >= 0"));
        }
        if !(self.cohesion_scale.is_finite() && self.cohesion_scale >= 0.0) {
            return Err((
                "cohesion_scale",
                self.cohesion_scale,
                "must be >= 0 (1 = the law's cohesion)",
            ));
        }
        Ok(())
    }
}

/// Errors in material definitions.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MaterialError {
    /// A constant is out of its physical range.
    #[error("material '{material}': {field} = {value} {why}")]
    Invalid {
        /// Material name.
        material: String,
        /// Offending field.
        field: &'static str,
        /// Offending value.
        value: f64,
        /// What the value must satisfy.
        why: &'static str,
    },
    /// A pair entry names a material that does not exist.
    #[error(
        "pair table names unknown material '{0}': define it under [[materials]] or fix the name"
    )]
    UnknownMaterial(String),
    /// Two materials share a name.
    #[error("material '{0}' is defined twice: material names must be unique")]
    Duplicate(String),
    /// Two rigid bodies would have infinite contact stiffness.
    #[error("materials '{0}' and '{1}' are both rigid: their contact stiffness would be infinite")]
    BothRigid(String, String),
}

/// Precomputed constants of one material pair, as the contact parts use them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairParams {
    /// Effective Young's modulus Y* (E*).
    pub youngs_eff: f64,
    /// Effective (Mindlin) shear modulus G*.
    pub shear_eff: f64,
    /// Restitution e.
    pub restitution: f64,
    /// Damping ratio β = ln e / sqrt(ln² e + π²) (≤ 0).
    pub beta: f64,
    /// Sliding friction μ.
    pub friction: f64,
    /// Rolling friction μ_r.
    pub rolling_friction: f64,
    /// Smaller of the two yield strengths (hysteretic parts), Pa.
    pub yield_strength: f64,
    /// Multiple of the law's cohesion acting on this pair ([`PairCoefficients::cohesion_scale`]).
    pub cohesion_scale: f64,
}

impl PairParams {
    /// Mixes two materials with the given pair coefficients.
    pub fn mix(a: &Material, b: &Material, c: PairCoefficients) -> Self {
        let ln_e = c.restitution.ln();
        let beta = if c.restitution >= 1.0 {
            0.0
        } else {
            ln_e / (ln_e * ln_e + std::f64::consts::PI * std::f64::consts::PI).sqrt()
        };
        let ys = [a.yield_strength, b.yield_strength]
            .into_iter()
            .filter(|y| *y > 0.0)
            .fold(f64::INFINITY, f64::min);
        Self {
            youngs_eff: 1.0 / (a.compliance_normal() + b.compliance_normal()),
            shear_eff: 1.0 / (a.compliance_shear() + b.compliance_shear()),
            restitution: c.restitution,
            beta,
            friction: c.friction,
            rolling_friction: c.rolling_friction,
            yield_strength: if ys.is_finite() { ys } else { 0.0 },
            cohesion_scale: c.cohesion_scale,
        }
    }
}

/// Explicit coefficients for one pair of named materials.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PairEntry {
    /// The two material names (order does not matter).
    pub materials: [String; 2],
    /// Their coefficients.
    #[serde(flatten)]
    pub coefficients: PairCoefficients,
}

/// All materials of a simulation and the dense table of their pair parameters.
#[derive(Clone, Debug)]
pub struct MaterialTable {
    materials: Vec<Material>,
    pairs: Vec<PairParams>,
}

impl MaterialTable {
    /// Builds the table; unlisted pairs use the mean of the two materials' defaults.
    pub fn new(materials: Vec<Material>, entries: &[PairEntry]) -> Result<Self, MaterialError> {
        for (k, m) in materials.iter().enumerate() {
            m.validate()?;
            if materials[..k].iter().any(|o| o.name == m.name) {
                return Err(MaterialError::Duplicate(m.name.clone()));
            }
        }
        let n = materials.len();
        let mut coeffs = vec![None; n * n];
        for e in entries {
            let idx = |name: &String| {
                materials
                    .iter()
                    .position(|m| &m.name == name)
                    .ok_or_else(|| MaterialError::UnknownMaterial(name.clone()))
            };
            let (a, b) = (idx(&e.materials[0])?, idx(&e.materials[1])?);
            e.coefficients
                .validate()
                .map_err(|(field, value, why)| MaterialError::Invalid {
                    material: format!("{}-{}", e.materials[0], e.materials[1]),
                    field,
                    value,
                    why,
                })?;
            coeffs[a * n + b] = Some(e.coefficients);
            coeffs[b * n + a] = Some(e.coefficients);
        }
        let mut pairs = Vec::with_capacity(n * n);
        for a in 0..n {
            for b in 0..n {
                let (ma, mb) = (&materials[a], &materials[b]);
                let c = coeffs[a * n + b].unwrap_or_else(|| {
                    let (x, y) = (ma.defaults, mb.defaults);
                    PairCoefficients {
                        restitution: 0.5 * (x.restitution + y.restitution),
                        friction: 0.5 * (x.friction + y.friction),
                        rolling_friction: 0.5 * (x.rolling_friction + y.rolling_friction),
                        cohesion_scale: 0.5 * (x.cohesion_scale + y.cohesion_scale),
                    }
                });
                pairs.push(PairParams::mix(ma, mb, c));
            }
        }
        Ok(Self { materials, pairs })
    }

    /// Number of materials.
    pub fn len(&self) -> usize {
        self.materials.len()
    }

    /// True when there are no materials.
    pub fn is_empty(&self) -> bool {
        self.materials.is_empty()
    }

    /// The materials, indexed by material id.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// Index of the material with this name.
    pub fn id(&self, name: &str) -> Option<u16> {
        self.materials
            .iter()
            .position(|m| m.name == name)
            .map(|i| i as u16)
    }

    /// Pair parameters of materials a and b.
    #[inline]
    pub fn pair(&self, a: u16, b: u16) -> &PairParams {
        &self.pairs[a as usize * self.materials.len() + b as usize]
    }

    /// Changes the friction coefficient of pair (a, b) (both orders), e.g. for a friction that
    /// varies with the operating point; other coefficients stay.
    pub fn set_pair_friction(&mut self, a: u16, b: u16, friction: f64) {
        let n = self.materials.len();
        for (x, y) in [(a, b), (b, a)] {
            self.pairs[x as usize * n + y as usize].friction = friction;
        }
    }

    /// Changes the cohesion scale of pair (a, b) (both orders); other coefficients stay.
    pub fn set_pair_cohesion_scale(&mut self, a: u16, b: u16, scale: f64) {
        let n = self.materials.len();
        for (x, y) in [(a, b), (b, a)] {
            self.pairs[x as usize * n + y as usize].cohesion_scale = scale;
        }
    }

    /// Fails if two rigid materials are in the table and could meet.
    pub fn check_not_both_rigid(&self, a: u16, b: u16) -> Result<(), MaterialError> {
        let (ma, mb) = (&self.materials[a as usize], &self.materials[b as usize]);
        if ma.rigid && mb.rigid {
            return Err(MaterialError::BothRigid(ma.name.clone(), mb.name.clone()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn effective_moduli_match_liggghts_forms() {
        let m = Material::new("bed", 2600.0, 5.2e7, 0.3);
        let p = PairParams::mix(&m, &m, PairCoefficients::default());
        let y = 1.0 / (2.0 * (1.0 - 0.09) / 5.2e7);
        let g = 1.0 / (2.0 * 2.0 * (2.0 - 0.3) * (1.0 + 0.3) / 5.2e7);
        assert!((p.youngs_eff - y).abs() < 1e-6 * y);
        assert!((p.shear_eff - g).abs() < 1e-6 * g);
    }

    #[test]
    fn rigid_partner_drops_its_term_and_unlisted_pairs_are_mixed() {
        let mut wall = Material::new("wall", 7800.0, 1.0, 0.3);
        wall.rigid = true;
        let mut ball = Material::new("ball", 2700.0, 7.0e10, 0.3);
        ball.defaults.friction = 0.2;
        wall.defaults.friction = 0.4;
        let t = MaterialTable::new(vec![ball, wall], &[]).unwrap();
        let p = t.pair(0, 1);
        assert!((p.youngs_eff - 7.0e10 / 0.91).abs() < 1.0);
        assert!((p.friction - 0.3).abs() < 1e-12);
    }

    #[test]
    fn bad_materials_are_named() {
        let m = Material::new("clay", -1.0, 1e7, 0.3);
        let err = MaterialTable::new(vec![m], &[]).unwrap_err();
        assert!(err.to_string().contains("clay") && err.to_string().contains("density"));
        let entry = PairEntry {
            materials: ["a".into(), "nope".into()],
            coefficients: PairCoefficients::default(),
        };
        let err =
            MaterialTable::new(vec![Material::new("a", 1.0, 1.0, 0.3)], &[entry]).unwrap_err();
        assert_eq!(err, MaterialError::UnknownMaterial("nope".into()));
    }
}
