//! Angle-of-repose test: a hollow-cylinder lift rig and a robust measurement of the heap's
//! angle from particle positions (reference `dem-models.md` §11).
//!
//! Measurement: particles are split into azimuthal sectors around the heap axis; in each
//! sector, radial bins of one mean diameter hold the 95th-percentile height of particle tops
//! (z + r); the heap's toe is the outermost bin whose surface stands more than 1.5 mean
//! diameters above the floor; a straight line is fitted by least squares to the bins between
//! 20 % and 80 % of the toe radius (apex and toe excluded); θ = atan|slope|. The angle is the
//! mean over sectors, reported with the sectors' standard deviation.

use crate::contact::ContactLaw;
use crate::domain::Domain;
use crate::material::{Material, MaterialTable, PairEntry};
use crate::motion::{PrescribedMotion, TimeFunction, Translation};
use crate::packing::{random_box, RadiusDistribution};
use crate::shapes::open_cylinder;
use crate::simulation::{RestMeasure, SimError, SimulationBuilder, TimeStep};
use crate::wall::Wall;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// A measured heap angle.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ReposeAngle {
    /// Mean over sectors, degrees.
    pub angle_deg: f64,
    /// Standard deviation over sectors, degrees.
    pub spread_deg: f64,
    /// Each sector's angle, degrees.
    pub sector_angles_deg: Vec<f64>,
    /// Heap height above the floor, m.
    pub height_m: f64,
    /// Mean toe radius, m.
    pub toe_radius_m: f64,
}

/// Why an angle could not be measured.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReposeError {
    /// Too few particles or bins to fit a flank.
    #[error("cannot measure a heap angle: {0}")]
    NoHeap(String),
}

/// Measures the heap angle around the vertical axis through `centre` (x, y), floor at `floor_z`.
pub fn measure_angle(
    pos: &[Vec3],
    radius: &[f64],
    centre: [f64; 2],
    floor_z: f64,
    sectors: usize,
) -> Result<ReposeAngle, ReposeError> {
    if pos.len() < 50 || sectors == 0 {
        return Err(ReposeError::NoHeap(format!(
            "{} particles, {sectors} sectors (need ≥ 50 particles)",
            pos.len()
        )));
    }
    let d_mean = 2.0 * radius.iter().sum::<f64>() / radius.len() as f64;
    let mut per_sector: Vec<Vec<(f64, f64)>> = vec![Vec::new(); sectors];
    let mut top: f64 = floor_z;
    for (p, r) in pos.iter().zip(radius) {
        let (dx, dy) = (p.x - centre[0], p.y - centre[1]);
        let rr = (dx * dx + dy * dy).sqrt();
        let a = dy.atan2(dx).rem_euclid(2.0 * std::f64::consts::PI);
        let s = ((a / (2.0 * std::f64::consts::PI) * sectors as f64) as usize).min(sectors - 1);
        per_sector[s].push((rr, p.z + r));
        top = top.max(p.z + r);
    }
    let mut angles = Vec::new();
    let mut toes = Vec::new();
    for pts in &per_sector {
        let r_max = pts.iter().map(|p| p.0).fold(0.0, f64::max);
        let nb = (r_max / d_mean).ceil() as usize + 1;
        let mut bins: Vec<Vec<f64>> = vec![Vec::new(); nb];
        for &(rr, z) in pts {
            bins[((rr / d_mean) as usize).min(nb - 1)].push(z);
        }
        let surface: Vec<Option<f64>> = bins
            .iter_mut()
            .map(|b| {
                if b.len() < 2 {
                    return None;
                }
                b.sort_by(|x, y| x.total_cmp(y));
                Some(b[((b.len() - 1) as f64 * 0.95).round() as usize])
            })
            .collect();
        let toe = surface
            .iter()
            .enumerate()
            .filter(|(_, z)| z.is_some_and(|z| z > floor_z + 1.5 * d_mean))
            .map(|(k, _)| k)
            .max();
        let Some(toe) = toe else { continue };
        let toe_r = (toe as f64 + 0.5) * d_mean;
        let fit: Vec<(f64, f64)> = surface
            .iter()
            .enumerate()
            .filter_map(|(k, z)| {
                let rc = (k as f64 + 0.5) * d_mean;
                (rc >= 0.2 * toe_r && rc <= 0.8 * toe_r).then_some((rc, (*z)?))
            })
            .collect();
        if fit.len() < 3 {
            continue;
        }
        let n = fit.len() as f64;
        let (mx, my) = (
            fit.iter().map(|p| p.0).sum::<f64>() / n,
            fit.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let sxx: f64 = fit.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let sxy: f64 = fit.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        if sxx <= 0.0 {
            continue;
        }
        angles.push((sxy / sxx).abs().atan().to_degrees());
        toes.push(toe_r);
    }
    if angles.len() < sectors.div_ceil(2) {
        return Err(ReposeError::NoHeap(format!(
            "only {} of {sectors} sectors have a flank of at least 3 bins: the heap is too flat or too small for its particles",
            angles.len()
        )));
    }
    let m = angles.iter().sum::<f64>() / angles.len() as f64;
    let sd = (angles.iter().map(|a| (a - m).powi(2)).sum::<f64>()
        / (angles.len().max(2) - 1) as f64)
        .sqrt();
    Ok(ReposeAngle {
        angle_deg: m,
        spread_deg: sd,
        sector_angles_deg: angles,
        height_m: top - floor_z,
        toe_radius_m: toes.iter().sum::<f64>() / toes.len() as f64,
    })
}

/// The hollow-cylinder lift rig: fill a tube standing on a floor, let it settle, lift the
/// tube slowly, let the heap come to rest, measure.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CylinderLift {
    /// Tube radius, m.
    pub cylinder_radius: f64,
    /// Tube height, m.
    pub cylinder_height: f64,
    /// Lift speed, m/s (lift slowly: results fall with faster lifting).
    pub lift_speed: f64,
    /// Particle count.
    pub particles: usize,
    /// Radius distribution.
    pub radius: RadiusDistribution,
    /// Random seed of the fill.
    pub seed: u64,
    /// Longest time the fill may take to come to rest before the lift, s.
    pub settle_s: f64,
    /// Longest time the heap may take to come to rest after the tube has cleared it, s.
    pub rest_s: f64,
    /// At rest when the kinetic energy per grain is below this fraction of m g r.
    #[serde(default = "default_rest_tolerance")]
    pub rest_tolerance: f64,
}

fn default_rest_tolerance() -> f64 {
    1e-3
}

impl Default for CylinderLift {
    fn default() -> Self {
        Self {
            cylinder_radius: 0.04,
            cylinder_height: 0.12,
            lift_speed: 0.05,
            particles: 1500,
            radius: RadiusDistribution::Scaled {
                base: 0.003,
                scale: [0.5, 1.5],
            },
            seed: 1,
            settle_s: 3.0,
            rest_s: 1.0,
            rest_tolerance: default_rest_tolerance(),
        }
    }
}

/// Outcome of a rig run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct LiftResult {
    /// The measured angle.
    pub angle: ReposeAngle,
    /// Steps taken.
    pub steps: u64,
    /// Particles simulated.
    pub particles: usize,
    /// Time step, s.
    pub dt: f64,
}

/// Errors of the rig.
#[derive(Debug, thiserror::Error)]
pub enum LiftError {
    /// Simulation failure.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Measurement failure.
    #[error(transparent)]
    Measure(#[from] ReposeError),
    /// Bad setup.
    #[error("{0}")]
    Invalid(String),
}

impl CylinderLift {
    /// Runs the rig with `soil` particles on a floor and tube of `wall` material.
    pub fn run(
        &self,
        law: ContactLaw,
        soil: Material,
        wall: Material,
        pairs: &[PairEntry],
    ) -> Result<LiftResult, LiftError> {
        let rc = self.cylinder_radius;
        let (r_min, r_max) = self.radius.bounds();
        let half = std::f64::consts::FRAC_1_SQRT_2 * (rc - r_max);
        // Random insertion needs room (solid fraction ≲ 0.2): a taller tube if necessary.
        let mean_r3 = (r_max.powi(4) - r_min.powi(4)) / (4.0 * (r_max - r_min).max(1e-300));
        let mean_r3 = if r_max > r_min {
            mean_r3
        } else {
            r_max.powi(3)
        };
        let solid = self.particles as f64 * 4.0 / 3.0 * std::f64::consts::PI * mean_r3;
        let h = self.cylinder_height.max(solid / (0.2 * 4.0 * half * half));
        let fill = random_box(
            Vec3::new(-half, -half, 0.0),
            Vec3::new(half, half, h),
            self.particles,
            &self.radius,
            0,
            self.seed,
            0,
        )
        .map_err(|e| LiftError::Invalid(format!("filling the tube: {e}")))?;
        let table = MaterialTable::new(vec![soil, wall], pairs).map_err(SimError::from)?;
        let tube = open_cylinder(Vec3::zeros(), rc, h, 48, 3)
            .map_err(|e| LiftError::Invalid(e.to_string()))?;
        let span = 6.0 * rc + h;
        let domain = Domain {
            lo: [-span; 3],
            hi: [span, span, 3.0 * h + span],
            periodic: [false; 3],
        };
        let mut sim = SimulationBuilder::new(table, law, domain)
            .time_step(TimeStep::RayleighFraction(0.2))
            // The fastest impact is that of a grain falling the fill's height.
            .impact_velocity((2.0 * 9.81 * h).sqrt())
            .particles(fill)
            .wall(Wall::plane("floor", Vec3::zeros(), Vec3::z(), 1))
            .wall(Wall::mesh("tube", tube, 1, None))
            .build()?;
        const TUBE: usize = 1;
        // The fill rains from up to `h` (about 1.4 m for the default 2000-grain rig): the lift
        // starts only once it is at rest, else the tube would rise over falling grains and the
        // rig would lift for the height of a fill still in the air.
        let at_rest = sim.settle(
            RestMeasure::Translational,
            self.rest_tolerance,
            self.settle_s,
        )?;
        if !at_rest {
            tracing::warn!(
                "the rig's fill was still moving after {} s; lifting anyway",
                self.settle_s
            );
        }
        let t_lift = sim.time();
        sim.set_wall_kinematics(
            TUBE,
            Some(Box::new(PrescribedMotion {
                pivot: [0.0; 3],
                translation: vec![Translation {
                    direction: [0.0, 0.0, 1.0],
                    functions: vec![TimeFunction::Ramp {
                        t_start: t_lift,
                        t_end: t_lift + 1e-3,
                        from: 0.0,
                        to: self.lift_speed,
                    }],
                }],
                rotation: None,
            })),
        );
        // Lift until the rim clears the soil inside the tube's footprint, leaving out grains
        // that rise with the tube (cohesive soil hanging on its wall). The fill's top bounds it.
        let z_top = (0..sim.particles.len())
            .map(|k| sim.particles.pos[k].z + sim.particles.radius[k])
            .fold(0.0, f64::max);
        let lift_max = (z_top + 2.0 * r_max) / self.lift_speed;
        let chunk = ((0.02 / sim.dt()).ceil() as u64).max(1);
        while sim.time() - t_lift < lift_max {
            sim.run(chunk)?;
            let rim = sim.walls()[TUBE].state().origin.z;
            let p = &sim.particles;
            let top = (0..p.len())
                .filter(|&k| {
                    p.vel[k].z < 0.5 * self.lift_speed
                        && p.pos[k].x.powi(2) + p.pos[k].y.powi(2) < rc * rc
                })
                .map(|k| p.pos[k].z + p.radius[k])
                .fold(0.0, f64::max);
            if rim > top {
                break;
            }
        }
        let lifted_s = sim.time() - t_lift;
        sim.settle(RestMeasure::Translational, self.rest_tolerance, self.rest_s)?;
        tracing::debug!(
            settled_s = t_lift,
            z_top,
            lifted_s,
            rested_s = sim.time() - t_lift - lifted_s,
            "rig run"
        );
        let steps = sim.steps();
        let p = &sim.particles;
        // Grains that rolled far away, or that cling to the lifted tube (cohesive soils), are
        // not part of the heap: keep those below the tube's rim.
        let rim = sim.walls()[1].state().origin.z;
        let keep: Vec<usize> = (0..p.len())
            .filter(|&k| {
                p.pos[k].z > -1e-3
                    && p.pos[k].z + p.radius[k] < rim
                    && (p.pos[k].x.powi(2) + p.pos[k].y.powi(2)).sqrt() < 5.0 * rc
            })
            .collect();
        let pos: Vec<Vec3> = keep.iter().map(|&k| p.pos[k]).collect();
        let rad: Vec<f64> = keep.iter().map(|&k| p.radius[k]).collect();
        let angle = measure_angle(&pos, &rad, [0.0, 0.0], 0.0, 8)?;
        Ok(LiftResult {
            angle,
            steps,
            particles: p.len(),
            dt: sim.dt(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Particles filling a cone of the given angle (a lattice clipped by the cone surface).
    fn cone(angle_deg: f64, base: f64, r: f64) -> (Vec<Vec3>, Vec<f64>) {
        let h = base * angle_deg.to_radians().tan();
        let mut p = Vec::new();
        let step = 2.0 * r;
        let n = (base / step) as i64 + 1;
        for i in -n..=n {
            for j in -n..=n {
                for k in 0..=((h / step) as i64) {
                    let (x, y, z) = (i as f64 * step, j as f64 * step, r + k as f64 * step);
                    let rr = (x * x + y * y).sqrt();
                    if z + r <= h * (1.0 - rr / base) + 1e-12 {
                        p.push(Vec3::new(x, y, z));
                    }
                }
            }
        }
        let rad = vec![r; p.len()];
        (p, rad)
    }

    #[test]
    fn measures_synthetic_cones() {
        for a in [20.0, 30.0, 40.0] {
            let (p, r) = cone(a, 0.1, 0.002);
            let m = measure_angle(&p, &r, [0.0, 0.0], 0.0, 8).unwrap();
            assert!(
                (m.angle_deg - a).abs() < 2.0,
                "{a}: measured {}",
                m.angle_deg
            );
            assert!(m.spread_deg < 2.0);
        }
    }

    #[test]
    fn a_flat_layer_is_not_a_heap() {
        let mut p = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                p.push(Vec3::new(
                    i as f64 * 0.004 - 0.08,
                    j as f64 * 0.004 - 0.08,
                    0.002,
                ));
            }
        }
        let r = vec![0.002; p.len()];
        // One grain thick: no flank to fit.
        assert!(measure_angle(&p, &r, [0.0, 0.0], 0.0, 8).is_err());
    }
}
