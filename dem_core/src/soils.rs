//! The shipped material sets of the two soils (files under `dem_core/materials/`, compiled in),
//! parsed into a contact law and a material table.

use crate::contact::ContactLaw;
use crate::material::{Material, MaterialError, MaterialTable, PairEntry};
use serde::{Deserialize, Serialize};

/// A named material set: the contact law, the materials and their pair table.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSet {
    /// Set name (`clay`, `sandy-loam`).
    pub name: String,
    /// Contact law for every pair.
    pub contact: ContactLaw,
    /// Materials.
    pub materials: Vec<Material>,
    /// Explicit pair coefficients.
    #[serde(default)]
    pub pairs: Vec<PairEntry>,
    /// Parallel-bond parameters for bonded bodies (the crop), if the set has them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bonds: Option<crate::bond::ParallelBond>,
}

/// Errors loading a material set.
#[derive(Debug, thiserror::Error)]
pub enum MaterialSetError {
    /// Unknown set name.
    #[error("unknown soil '{0}': use 'clay' or 'sandy-loam'")]
    Unknown(String),
    /// TOML problem.
    #[error("material set: {0}")]
    Parse(String),
    /// Bad materials.
    #[error(transparent)]
    Material(#[from] MaterialError),
}

const SANDY_LOAM: &str = include_str!("../materials/sandy_loam.toml");
const CLAY: &str = include_str!("../materials/clay.toml");

impl MaterialSet {
    /// Parses a material-set TOML text.
    pub fn from_toml(text: &str) -> Result<Self, MaterialSetError> {
        toml::from_str(text).map_err(|e| MaterialSetError::Parse(e.to_string()))
    }

    /// A shipped set by name.
    pub fn builtin(name: &str) -> Result<Self, MaterialSetError> {
        match name {
            "sandy-loam" | "sandy_loam" => Self::from_toml(SANDY_LOAM),
            "clay" => Self::from_toml(CLAY),
            _ => Err(MaterialSetError::Unknown(name.to_string())),
        }
    }

    /// The material table.
    pub fn table(&self) -> Result<MaterialTable, MaterialError> {
        MaterialTable::new(self.materials.clone(), &self.pairs)
    }

    /// Index of a material by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.materials.iter().position(|m| m.name == name)
    }

    /// Serialises back to TOML (for calibrated sets).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_sets_parse_and_carry_the_published_values() {
        let s = MaterialSet::builtin("sandy-loam").unwrap();
        let t = s.table().unwrap();
        let soil = t.id("soil").unwrap();
        let steel = t.id("steel").unwrap();
        assert!((t.materials()[soil as usize].shear_modulus() - 1.7e7).abs() < 1.0);
        assert!(
            (t.materials()[t.id("tuber").unwrap() as usize].shear_modulus() - 4.23e6).abs() < 1.0
        );
        let p = t.pair(soil, t.id("root").unwrap());
        assert_eq!(
            (p.restitution, p.friction, p.rolling_friction),
            (0.439, 0.195, 0.015)
        );
        assert_eq!(t.pair(soil, steel).friction, 0.45);
        assert!(MaterialSet::builtin("loam").is_err());
        assert!(s.bonds.is_some());
        let back = MaterialSet::from_toml(&s.to_toml()).unwrap();
        assert_eq!(back, s);
        let c = MaterialSet::builtin("clay").unwrap();
        let t = c.table().unwrap();
        let (soil, steel) = (t.id("soil").unwrap(), t.id("steel").unwrap());
        assert_eq!(t.pair(soil, steel).restitution, 0.05);
        assert_eq!(t.pair(soil, soil).yield_strength, 2.21e6);
        c.contact.validate().unwrap();
        c.contact.validate_pair(t.pair(soil, steel)).unwrap();
        assert_eq!(MaterialSet::from_toml(&c.to_toml()).unwrap(), c);
    }
}
