//! Walls: infinite flat planes and triangle meshes, optionally moving by prescribed kinematics.
//! The force and torque each wall takes from the particles are summed every step: that is how
//! every tool force in this product is measured.

use crate::mesh::TriMesh;
use crate::motion::{Kinematics, RigidState};
use nalgebra::{Point3, Vector3};

type Vec3 = Vector3<f64>;

/// Geometry of a wall in its reference configuration.
#[derive(Clone, Debug)]
pub enum WallShape {
    /// Half-space boundary: particles live on the side `normal` points to.
    Plane {
        /// A point on the plane.
        point: Vec3,
        /// Unit normal pointing into the particle region.
        normal: Vec3,
    },
    /// A triangle mesh; both faces, edges and vertices are contact surfaces.
    Mesh(TriMesh),
}

/// Force and torque on a wall from the particles, accumulated over one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallLoad {
    /// Force on the wall, N.
    pub force: Vec3,
    /// Torque on the wall about its reference point (the motion pivot), N m. Rolling-resistance
    /// torques are excluded, as in EDEM since 2018.
    pub torque: Vec3,
    /// Number of contacts that produced it.
    pub contacts: u32,
}

/// A wall in the simulation.
#[derive(Debug)]
pub struct Wall {
    /// Name used in outputs.
    pub name: String,
    /// Reference geometry.
    pub shape: WallShape,
    /// Material index.
    pub material: u16,
    /// Prescribed motion; `None` = fixed.
    pub kinematics: Option<Box<dyn Kinematics>>,
    /// Reference point for torques when the wall does not move.
    pub torque_origin: Vec3,
    pub(crate) state: RigidState,
    /// Current vertex positions (meshes).
    pub(crate) positions: Vec<Vec3>,
    /// Vertex positions (or the plane point) at the last neighbour build.
    pub(crate) positions_at_build: Vec<Vec3>,
    pub(crate) load: WallLoad,
}

impl Wall {
    /// A fixed infinite plane.
    pub fn plane(name: &str, point: Vec3, normal: Vec3, material: u16) -> Self {
        let n = normal.normalize();
        Self::new(name, WallShape::Plane { point, normal: n }, material, None)
    }

    /// A mesh wall, fixed or moving.
    pub fn mesh(
        name: &str,
        mesh: TriMesh,
        material: u16,
        kinematics: Option<Box<dyn Kinematics>>,
    ) -> Self {
        Self::new(name, WallShape::Mesh(mesh), material, kinematics)
    }

    /// Any wall.
    pub fn new(
        name: &str,
        shape: WallShape,
        material: u16,
        kinematics: Option<Box<dyn Kinematics>>,
    ) -> Self {
        let mut w = Self {
            name: name.to_string(),
            shape,
            material,
            kinematics,
            torque_origin: Vec3::zeros(),
            state: RigidState::identity(Vec3::zeros()),
            positions: Vec::new(),
            positions_at_build: Vec::new(),
            load: WallLoad::default(),
        };
        w.update(0.0);
        w.positions_at_build = w.positions.clone();
        w
    }

    /// Moves the wall to time t.
    pub(crate) fn update(&mut self, t: f64) {
        self.state = match &self.kinematics {
            Some(k) => k.state(t),
            None => RigidState::identity(self.torque_origin),
        };
        let tf = self.state.transform;
        match &self.shape {
            WallShape::Plane { point, .. } => {
                self.positions.clear();
                self.positions.push((tf * Point3::from(*point)).coords);
            }
            WallShape::Mesh(m) => {
                self.positions.clear();
                self.positions
                    .extend(m.vertices().iter().map(|v| (tf * Point3::from(*v)).coords));
            }
        }
    }

    /// Current plane (point, unit normal); `None` for meshes.
    pub(crate) fn current_plane(&self) -> Option<(Vec3, Vec3)> {
        match &self.shape {
            WallShape::Plane { normal, .. } => {
                Some((self.positions[0], self.state.transform.rotation * normal))
            }
            WallShape::Mesh(_) => None,
        }
    }

    /// Largest displacement of any wall point since the last neighbour build. A rotating plane
    /// has no bounded displacement, so it reports infinity (rebuild every step).
    pub(crate) fn displacement_since_build(&self) -> f64 {
        match &self.shape {
            WallShape::Plane { normal, .. } => {
                let n_now = self.state.transform.rotation * normal;
                if (n_now - normal).norm() > 1e-12 {
                    return f64::INFINITY;
                }
                (self.positions[0] - self.positions_at_build[0])
                    .dot(normal)
                    .abs()
            }
            WallShape::Mesh(_) => self
                .positions
                .iter()
                .zip(&self.positions_at_build)
                .map(|(a, b)| (a - b).norm_squared())
                .fold(0.0, f64::max)
                .sqrt(),
        }
    }

    /// Load accumulated in the last step.
    pub fn load(&self) -> WallLoad {
        self.load
    }

    /// Current rigid state (pose and velocity).
    pub fn state(&self) -> &RigidState {
        &self.state
    }

    /// Current vertex positions of a mesh wall (empty slice semantics for planes: the point).
    pub fn current_positions(&self) -> &[Vec3] {
        &self.positions
    }
}
