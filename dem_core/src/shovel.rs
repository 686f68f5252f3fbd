//! Parametric meshes of the harvester's two digging shovels: the **fork-shaped** shovel used in
//! the field and the **S-shaped** shovel evaluated in DEM (reference: `harvester.md`, "The
//! machine"), built in code as zero-thickness surfaces, with the pivot pin they vibrate about.
//!
//! # Frame
//! x is the travel direction (the shovel moves towards +x), y runs across the working width
//! (the tool is centred on y = 0), z is up with the undisturbed soil surface at z = 0. The
//! cutting edge is the front of the tool (its largest x, at `edge_x`) and its lowest line, at
//! z = −`depth`; the body rises rearward (towards −x) to the rear lip, where the soil–tuber
//! conveyor takes over.
//!
//! # Surfaces
//! Both shovels are **zero-thickness surfaces**, like the benchmark blade `data/bench/blade.stl`:
//! [`TriMesh::sphere_contacts`] pushes on either face, so soil above the plate (being lifted)
//! and soil below it (being cut off) both act on it. A real shovel is an 8–12 mm steel plate;
//! modelling that as a closed plate would add end faces of a few mm, smaller than the soil
//! particles, for no gain in draught, and would double the triangle count. Every triangle is
//! wound so its normal points up and forward (the face the lifted soil slides on).
//!
//! Each surface is a y-extrusion of a polyline section, so a cell between two section points
//! and two y grid lines is a planar quad split into two triangles. Cells are at most
//! `max_edge / √2` along the section and across y, so no triangle edge (diagonals included)
//! exceeds `max_edge`: a sphere–mesh candidate list then holds only a few triangles.
//!
//! # Dimensions
//! The real geometry of the 4U-1600A shovels is not published; these defaults fit the
//! description (1.6 m wide, digging at 200 mm, lifting the soil to a conveyor at the rear) and
//! are all parameters.
//!
//! | parameter | default | why |
//! |---|---|---|
//! | `working_width` | 1.6 m | the harvester's effective working width |
//! | `depth` | 0.20 m | the field tests' digging depth, below the 150 mm tuber layer |
//! | `edge_x` | 0 m | cutting edge at the frame origin; scenes translate the tool |
//! | `max_edge` | 25 mm | about a soil particle's size, so contact candidate lists stay short |
//! | `pivot_behind_edge`, `pivot_height` | 0.45 m, 0.30 m | pin above the rear of the shovel, clear of the lifted soil |
//! | fork `tine_count` × `tine_width` | 16 × 60 mm | pitch = width / count = 100 mm, so 40 mm gaps sieve soil but hold a tuber (~50 mm across) |
//! | fork `rake_deg` | 23° | middle of the usual 20–25° for lifting shares: steeper lifts in a shorter tool but raises draught |
//! | fork `length` (along the slope) | 0.50 m | lifts the cut layer 195 mm, so the rear ends sit 5 mm below the surface, at the conveyor entry |
//! | fork `crossbar_length`, `crossbar` | 80 mm, front | a solid share across the full width cuts the layer; the tines trail rearward as fingers |
//! | S `share_length`, `share_rake_deg` | 80 mm, 12° | a flat, low-rake share that cuts and starts the lift with little draught |
//! | S `concave_radius` | 0.50 m | lifting arc: steepens the surface from 12° to ~39° |
//! | S `convex_radius` | 0.40 m | guiding arc: flattens it again to the exit angle |
//! | S `exit_angle_deg` | 10° | soil leaves nearly level, onto the conveyor |
//! | S `rear_lip_z` | 0 m | conveyor entry at the soil surface (about 0.47 m behind the edge) |
//!
//! With these defaults the fork is 0.460 m long in x and rises to z = −4.6 mm; the S-shovel is
//! 0.471 m long in x, 0.518 m along its section, and rises to z = 0.
//!
//! # Fork
//! `tine_count` flat tines of `tine_width`, centred at pitch p = `working_width / tine_count`
//! (half a gap outside the outer tines, so the tool repeats with period p across y and its full
//! width is exactly `working_width`). All tines and the crossbar lie in one plane inclined at
//! `rake_deg`; the crossbar (`crossbar_length` along the slope) spans the full width at the
//! front (a solid share forming the cutting edge; default) or at the rear (the tines' tips are
//! then the cutting edge, and the bar is the rear lip). The crossbar shares vertices with every
//! tine, so the mesh is one connected piece. Tine ends are square (not pointed). The rear lip
//! height follows from depth, rake and length: z = −depth + length · sin(rake).
//!
//! # S-shape
//! The section, from the cutting edge rearward, is a flat share at `share_rake_deg`, then a
//! concave (lifting) circular arc of `concave_radius` that steepens the surface, then a convex
//! (guiding) arc of `convex_radius` that turns it back to `exit_angle_deg` at the rear lip at
//! z = `rear_lip_z`. The junctions are tangent-continuous. The steepest angle αm where the
//! arcs meet follows from the rise H the arcs must make:
//! cos αm = (R1 cos α0 + R2 cos α1 − H) / (R1 + R2). There are no side plates (they would be
//! wrong in a periodic strip). Facets of the arcs meet at small kinks, so the returned mesh's
//! smooth angle ([`TriMesh::with_smooth_angle`]) is set just above the largest kink: a sphere
//! on the concave side then gets one contact, not two ([`ShovelMesh::smooth_angle`]; reapply it
//! after an STL round trip).
//!
//! # Strips and periodicity
//! [`ShovelSpec::strip`] builds the part of the full tool with |y| ≤ width / 2, for periodic
//! strip simulations whose forces scale to the full tool by `working_width / width`. The strip
//! is an exact piece of the full tool (the same surface, the same section points). The S-shovel
//! is uniform across y, so any width works; the fork repeats with the tine pitch, so a fork
//! strip must be a whole number of pitches ([`ShovelSpec::y_period`]). Its ends fall at gap
//! centres when the number of pitches has the parity of `tine_count` (e.g. 2 pitches of the
//! 16-tine fork), otherwise on tine centrelines; both tile periodically.

use crate::mesh::{MeshError, TriMesh, DEFAULT_SMOOTH_ANGLE};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type Vec3 = Vector3<f64>;

/// Breakpoints across y closer than this (m) are one, so round-off never makes sliver cells.
const MERGE_TOL: f64 = 1e-9;
/// How far (in pitches) a fork strip width may be from a whole number of pitches.
const PITCH_TOL: f64 = 1e-9;
/// Smallest `max_edge` (m): below 1 mm a 1.6 m tool needs over 10⁷ triangles.
const MIN_MAX_EDGE: f64 = 1e-3;
/// The S-mesh smooth angle is this multiple of its largest facet kink, so every kink counts
/// as smooth with margin for round-off and the f32 of STL.
const SMOOTH_KINK_FACTOR: f64 = 1.5;
/// The arcs of the S-section must each turn at least this much (rad); less is a degenerate arc.
const MIN_ARC_TURN: f64 = 1e-6;

/// Errors from invalid shovel parameters or strip widths, or from building the mesh. A type of
/// its own because [`MeshError`] has no variant for bad parameters; `?` converts mesh errors.
#[derive(Debug, thiserror::Error)]
pub enum ShovelError {
    /// A parameter is out of range or not finite.
    #[error("shovel parameter `{name}` = {value} is invalid: {requirement}")]
    InvalidParameter {
        /// Field name in [`ShovelSpec`] or its shape.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy.
        requirement: String,
    },
    /// The S-section parameters are valid one by one but no S curve fits them together.
    #[error("S-shovel section cannot be built: {0}")]
    Section(String),
    /// The strip width is not positive or exceeds the tool.
    #[error(
        "strip width {width} m is invalid: it must be > 0 and at most the working width \
         {working_width} m"
    )]
    StripWidth {
        /// Requested strip width, m.
        width: f64,
        /// Working width of the full tool, m.
        working_width: f64,
    },
    /// A fork strip whose width is not a whole number of tine pitches.
    #[error(
        "strip width {width} m is {pitches:.6} tine pitches of {pitch} m: a fork strip must be a \
         whole number of pitches to tile the tool periodically; use a multiple of {pitch} m, \
         e.g. {nearest} m"
    )]
    StripNotWholePitches {
        /// Requested strip width, m.
        width: f64,
        /// Tine pitch, m.
        pitch: f64,
        /// width / pitch.
        pitches: f64,
        /// The nearest valid strip width, m.
        nearest: f64,
    },
    /// The mesh itself was rejected (should not happen for valid parameters).
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// Where the fork's solid crossbar joins the tines.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum CrossbarPosition {
    /// A solid share at the cutting edge; the tines trail rearward.
    #[default]
    Front,
    /// A bar at the rear lip; the tine tips form the cutting edge.
    Rear,
}

/// Fork-shaped shovel: a row of inclined tines joined by a solid crossbar.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ForkSpec {
    /// Number of tines across the working width (pitch = width / count).
    pub tine_count: usize,
    /// Width of one tine, m (less than the pitch; the rest is the gap).
    pub tine_width: f64,
    /// Inclination of the tool plane from horizontal, degrees.
    pub rake_deg: f64,
    /// Length of the tool along the slope, crossbar included, m.
    pub length: f64,
    /// Length of the crossbar along the slope, m.
    pub crossbar_length: f64,
    /// Whether the crossbar is at the front (cutting share) or the rear.
    pub crossbar: CrossbarPosition,
}

impl Default for ForkSpec {
    fn default() -> Self {
        Self {
            tine_count: 16,
            tine_width: 0.060,
            rake_deg: 23.0,
            length: 0.50,
            crossbar_length: 0.08,
            crossbar: CrossbarPosition::Front,
        }
    }
}

/// S-shaped shovel: a full-width plate whose section is a flat share, a concave arc and a
/// convex arc.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SShapedSpec {
    /// Length of the flat share along the slope, m (0 = the concave arc starts at the edge).
    pub share_length: f64,
    /// Rake of the share (and start angle of the concave arc) from horizontal, degrees.
    pub share_rake_deg: f64,
    /// Radius of the concave lifting arc, m.
    pub concave_radius: f64,
    /// Radius of the convex guiding arc, m.
    pub convex_radius: f64,
    /// Surface angle from horizontal at the rear lip, degrees.
    pub exit_angle_deg: f64,
    /// Height of the rear lip (the conveyor entry), m relative to the soil surface.
    pub rear_lip_z: f64,
}

impl Default for SShapedSpec {
    fn default() -> Self {
        Self {
            share_length: 0.08,
            share_rake_deg: 12.0,
            concave_radius: 0.50,
            convex_radius: 0.40,
            exit_angle_deg: 10.0,
            rear_lip_z: 0.0,
        }
    }
}

/// Which of the two shovels, with its shape parameters (TOML: `kind = "fork"` or
/// `kind = "s-shaped"` next to the fields).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ShovelShape {
    /// The fork-shaped shovel used in the field.
    Fork(ForkSpec),
    /// The S-shaped shovel evaluated in DEM.
    SShaped(SShapedSpec),
}

impl Default for ShovelShape {
    fn default() -> Self {
        ShovelShape::Fork(ForkSpec::default())
    }
}

/// A digging shovel: common placement and meshing parameters plus the shape.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ShovelSpec {
    /// Working width across y, m; the tool spans |y| ≤ width / 2.
    pub working_width: f64,
    /// Digging depth, m: the cutting edge is at z = −depth.
    pub depth: f64,
    /// x of the cutting edge (the front of the tool), m.
    pub edge_x: f64,
    /// Longest triangle edge, m.
    pub max_edge: f64,
    /// Horizontal distance of the pivot pin behind the cutting edge, m.
    pub pivot_behind_edge: f64,
    /// Height of the pivot pin above the soil surface, m.
    pub pivot_height: f64,
    /// Fork or S shape.
    pub shape: ShovelShape,
}

impl Default for ShovelSpec {
    fn default() -> Self {
        Self {
            working_width: 1.6,
            depth: 0.20,
            edge_x: 0.0,
            max_edge: 0.025,
            pivot_behind_edge: 0.45,
            pivot_height: 0.30,
            shape: ShovelShape::default(),
        }
    }
}

/// A built shovel: its mesh and the reference points a scene needs.
#[derive(Clone, Debug)]
pub struct ShovelMesh {
    /// The zero-thickness surface, normals up and forward.
    pub mesh: TriMesh,
    /// Pivot pin (the point the shovel vibrates about), m; on y = 0.
    pub pivot: Vec3,
    /// x of the cutting edge (the largest x of the mesh), m.
    pub cutting_edge_x: f64,
    /// Width across y actually meshed (the working width, or the strip width), m.
    pub working_width: f64,
    /// z of the cutting edge, the lowest point of the mesh (= −depth), m.
    pub lowest_z: f64,
    /// x of the rear lip (the smallest x of the mesh), m.
    pub rear_x: f64,
    /// z of the rear lip (the highest point of the mesh), m.
    pub rear_lip_z: f64,
    /// Period of the tool across y (the tine pitch), m; `None` when uniform across y.
    pub y_period: Option<f64>,
    /// Smooth angle set on `mesh`, rad (reapply after reading the mesh back from STL).
    pub smooth_angle: f64,
    /// One-line summary of the dimensions.
    pub description: String,
}

/// Section polyline from the cutting edge rearward, as (x, z) points.
struct Section {
    points: Vec<(f64, f64)>,
    /// Per segment (points[i] to points[i+1]): is it solid across the whole width (crossbar)?
    full_width: Vec<bool>,
}

fn invalid(name: &'static str, value: f64, requirement: &str) -> ShovelError {
    ShovelError::InvalidParameter {
        name,
        value,
        requirement: requirement.to_string(),
    }
}

/// Errors unless `ok` (which the caller computes so that NaN fails it).
fn require(ok: bool, name: &'static str, value: f64, requirement: &str) -> Result<(), ShovelError> {
    if ok {
        Ok(())
    } else {
        Err(invalid(name, value, requirement))
    }
}

/// Number of cells for a length so that each is at most `max_edge / √2`, hence every cell
/// diagonal at most `max_edge`.
fn cells(length: f64, max_edge: f64) -> usize {
    ((length * std::f64::consts::SQRT_2 / max_edge).ceil() as usize).max(1)
}

impl ShovelSpec {
    /// The default fork-shaped shovel.
    pub fn fork() -> Self {
        Self::default()
    }

    /// The default S-shaped shovel.
    pub fn s_shaped() -> Self {
        Self {
            shape: ShovelShape::SShaped(SShapedSpec::default()),
            ..Self::default()
        }
    }

    /// Period of the tool across y: the tine pitch for the fork, `None` for the S-shovel (it is
    /// uniform across y, so any strip width tiles).
    pub fn y_period(&self) -> Option<f64> {
        match &self.shape {
            ShovelShape::Fork(f) => Some(self.working_width / f.tine_count.max(1) as f64),
            ShovelShape::SShaped(_) => None,
        }
    }

    /// Builds the full-width tool.
    pub fn build(&self) -> Result<ShovelMesh, ShovelError> {
        self.validate()?;
        self.build_range(self.working_width)
    }

    /// Builds the part of the full tool with |y| ≤ `width` / 2; for the fork `width` must be a
    /// whole number of tine pitches (see the module docs).
    pub fn strip(&self, width: f64) -> Result<ShovelMesh, ShovelError> {
        self.validate()?;
        if !(width > 0.0 && width <= self.working_width * (1.0 + 1e-12)) {
            return Err(ShovelError::StripWidth {
                width,
                working_width: self.working_width,
            });
        }
        if let Some(pitch) = self.y_period() {
            let pitches = width / pitch;
            if (pitches - pitches.round()).abs() > PITCH_TOL {
                return Err(ShovelError::StripNotWholePitches {
                    width,
                    pitch,
                    pitches,
                    nearest: pitches.round().max(1.0) * pitch,
                });
            }
        }
        self.build_range(width.min(self.working_width))
    }

    /// Checks every parameter, with an error naming the first bad one.
    pub fn validate(&self) -> Result<(), ShovelError> {
        let positive = |name, v: f64| require(v > 0.0 && v.is_finite(), name, v, "must be > 0 m");
        positive("working_width", self.working_width)?;
        positive("depth", self.depth)?;
        require(
            self.edge_x.is_finite(),
            "edge_x",
            self.edge_x,
            "must be finite",
        )?;
        require(
            self.max_edge >= MIN_MAX_EDGE && self.max_edge.is_finite(),
            "max_edge",
            self.max_edge,
            "must be at least 0.001 m (finer meshes have over 10^7 triangles)",
        )?;
        require(
            self.pivot_behind_edge.is_finite(),
            "pivot_behind_edge",
            self.pivot_behind_edge,
            "must be finite",
        )?;
        require(
            self.pivot_height.is_finite(),
            "pivot_height",
            self.pivot_height,
            "must be finite",
        )?;
        match &self.shape {
            ShovelShape::Fork(f) => self.validate_fork(f),
            ShovelShape::SShaped(s) => self.s_section(s).map(|_| ()),
        }
    }

    fn validate_fork(&self, f: &ForkSpec) -> Result<(), ShovelError> {
        require(
            f.tine_count >= 1,
            "tine_count",
            f.tine_count as f64,
            "must be at least 1",
        )?;
        let pitch = self.working_width / f.tine_count as f64;
        require(
            f.tine_width > 0.0 && f.tine_width < pitch,
            "tine_width",
            f.tine_width,
            &format!("must be > 0 and below the pitch working_width / tine_count = {pitch} m"),
        )?;
        require(
            f.rake_deg > 0.0 && f.rake_deg < 90.0,
            "rake_deg",
            f.rake_deg,
            "must be between 0 and 90 degrees",
        )?;
        require(
            f.length > 0.0 && f.length.is_finite(),
            "length",
            f.length,
            "must be > 0 m",
        )?;
        require(
            f.crossbar_length > 0.0 && f.crossbar_length < f.length,
            "crossbar_length",
            f.crossbar_length,
            &format!(
                "must be > 0 and below the length {} m, leaving room for the tines",
                f.length
            ),
        )
    }

    fn fork_section(&self, f: &ForkSpec) -> Section {
        let (sin, cos) = f.rake_deg.to_radians().sin_cos();
        // Along-slope breakpoints: the crossbar and the tines are meshed separately so the line
        // where they join is a row of grid points shared by both.
        let (c, l) = (f.crossbar_length, f.length);
        let pieces = match f.crossbar {
            CrossbarPosition::Front => [(0.0, c, true), (c, l, false)],
            CrossbarPosition::Rear => [(0.0, l - c, false), (l - c, l, true)],
        };
        let mut points = vec![(self.edge_x, -self.depth)];
        let mut full_width = Vec::new();
        for (s0, s1, bar) in pieces {
            let n = cells(s1 - s0, self.max_edge);
            for k in 1..=n {
                // Exact end values, so the junction point and the rear lip carry no round-off.
                let s = if k == n {
                    s1
                } else {
                    s0 + (s1 - s0) * k as f64 / n as f64
                };
                points.push((self.edge_x - s * cos, -self.depth + s * sin));
                full_width.push(bar);
            }
        }
        Section { points, full_width }
    }

    /// Section of the S-shovel, validating its parameters; also returns the largest kink
    /// between consecutive facets (rad).
    fn s_section(&self, s: &SShapedSpec) -> Result<(Section, f64), ShovelError> {
        require(
            s.share_length >= 0.0 && s.share_length.is_finite(),
            "share_length",
            s.share_length,
            "must be >= 0 m",
        )?;
        require(
            s.share_rake_deg > 0.0 && s.share_rake_deg < 90.0,
            "share_rake_deg",
            s.share_rake_deg,
            "must be between 0 and 90 degrees",
        )?;
        let radius = |name, v: f64| require(v > 0.0 && v.is_finite(), name, v, "must be > 0 m");
        radius("concave_radius", s.concave_radius)?;
        radius("convex_radius", s.convex_radius)?;
        require(
            s.exit_angle_deg >= 0.0 && s.exit_angle_deg < 90.0,
            "exit_angle_deg",
            s.exit_angle_deg,
            "must be at least 0 and below 90 degrees, so the lip is the top of the tool",
        )?;
        require(
            s.rear_lip_z.is_finite(),
            "rear_lip_z",
            s.rear_lip_z,
            "must be finite",
        )?;
        let (a0, a1) = (s.share_rake_deg.to_radians(), s.exit_angle_deg.to_radians());
        let (r1, r2) = (s.concave_radius, s.convex_radius);
        let share_rise = s.share_length * a0.sin();
        // Rise the two arcs make: each contributes R (cos α_start − cos α_end) in z.
        let rise = s.rear_lip_z + self.depth - share_rise;
        let cos_m = (r1 * a0.cos() + r2 * a1.cos() - rise) / (r1 + r2);
        let am = cos_m.clamp(-1.0, 1.0).acos();
        if !(cos_m > 0.0 && cos_m < 1.0) || am < a0 + MIN_ARC_TURN || am < a1 + MIN_ARC_TURN {
            let hint = if am <= a0.max(a1) + MIN_ARC_TURN {
                "the rise is too small for these radii: use smaller radii, a shorter share or \
                 a higher rear_lip_z"
            } else {
                "the rise is too large for these radii (the surface would pass vertical): use \
                 larger radii or a lower rear_lip_z"
            };
            return Err(ShovelError::Section(format!(
                "the arcs must rise {rise:.4} m from {:.1}° to {:.1}° with radii {r1} m and \
                 {r2} m, which needs cos(steepest angle) = {cos_m:.4}; {hint}",
                s.share_rake_deg, s.exit_angle_deg
            )));
        }
        let h = self.max_edge;
        let mut points = vec![(self.edge_x, -self.depth)];
        let mut angles = Vec::new();
        let n0 = if s.share_length > 0.0 {
            cells(s.share_length, h)
        } else {
            0
        };
        let (sin0, cos0) = a0.sin_cos();
        for k in 1..=n0 {
            let d = s.share_length * k as f64 / n0 as f64;
            points.push((self.edge_x - d * cos0, -self.depth + d * sin0));
            angles.push(a0);
        }
        let start = *points.last().unwrap_or(&(self.edge_x, -self.depth));
        // Concave arc by angle: P(α) = P_a + R1 (−(sin α − sin α0), cos α0 − cos α), whose
        // tangent is R1 (−cos α, sin α), i.e. rearward and up at angle α.
        let n1 = cells(r1 * (am - a0), h);
        let arc1 = |a: f64| {
            (
                start.0 - r1 * (a.sin() - a0.sin()),
                start.1 + r1 * (a0.cos() - a.cos()),
            )
        };
        let mut prev = a0;
        for k in 1..=n1 {
            let a = a0 + (am - a0) * k as f64 / n1 as f64;
            points.push(arc1(a));
            angles.push(0.5 * (prev + a));
            prev = a;
        }
        let mid = arc1(am);
        // Convex arc by angle β falling from αm to α1: P(β) = P_m + R2 (−(sin αm − sin β),
        // cos β − cos αm).
        let n2 = cells(r2 * (am - a1), h);
        for k in 1..=n2 {
            let b = am - (am - a1) * k as f64 / n2 as f64;
            points.push((
                mid.0 - r2 * (am.sin() - b.sin()),
                mid.1 + r2 * (b.cos() - am.cos()),
            ));
            angles.push(0.5 * (prev + b));
            prev = b;
        }
        // Pin the lip to its parameter: the closed form reaches it only to round-off.
        if let Some(last) = points.last_mut() {
            last.1 = s.rear_lip_z;
        }
        let kink = angles
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        let full_width = vec![true; points.len() - 1];
        Ok((Section { points, full_width }, kink))
    }

    /// Builds the tool over |y| ≤ width / 2 (parameters already validated).
    fn build_range(&self, width: f64) -> Result<ShovelMesh, ShovelError> {
        let half = 0.5 * width;
        let (section, kink, tines, summary) = match &self.shape {
            ShovelShape::Fork(f) => {
                let pitch = self.working_width / f.tine_count as f64;
                let lo = -0.5 * self.working_width;
                let tines: Vec<(f64, f64)> = (0..f.tine_count)
                    .map(|i| {
                        let c = lo + (i as f64 + 0.5) * pitch;
                        (c - 0.5 * f.tine_width, c + 0.5 * f.tine_width)
                    })
                    .collect();
                let summary = format!(
                    "fork shovel: {} tines {:.0} mm wide at {:.0} mm pitch ({:.0} mm gaps), rake \
                     {:.1}°, {:.0} mm along the slope, {} crossbar {:.0} mm",
                    f.tine_count,
                    f.tine_width * 1e3,
                    pitch * 1e3,
                    (pitch - f.tine_width) * 1e3,
                    f.rake_deg,
                    f.length * 1e3,
                    match f.crossbar {
                        CrossbarPosition::Front => "front",
                        CrossbarPosition::Rear => "rear",
                    },
                    f.crossbar_length * 1e3
                );
                (self.fork_section(f), 0.0, tines, summary)
            }
            ShovelShape::SShaped(s) => {
                let (section, kink) = self.s_section(s)?;
                let summary = format!(
                    "S shovel: share {:.0} mm at {:.1}°, concave arc R {:.0} mm, convex arc R \
                     {:.0} mm, exit {:.1}°",
                    s.share_length * 1e3,
                    s.share_rake_deg,
                    s.concave_radius * 1e3,
                    s.convex_radius * 1e3,
                    s.exit_angle_deg
                );
                (section, kink, Vec::new(), summary)
            }
        };
        // Breakpoints across y: the strip ends and every tine edge inside them, so every cell
        // is wholly tine or wholly gap.
        let mut breaks = vec![-half, half];
        for &(a, b) in &tines {
            breaks.extend([a, b].into_iter().filter(|y| y.abs() < half));
        }
        breaks.sort_by(f64::total_cmp);
        breaks.dedup_by(|b, a| (*b - *a).abs() < MERGE_TOL);
        let mut ys = vec![breaks[0]];
        for w in breaks.windows(2) {
            let n = cells(w[1] - w[0], self.max_edge);
            for k in 1..n {
                ys.push(w[0] + (w[1] - w[0]) * k as f64 / n as f64);
            }
            ys.push(w[1]);
        }
        let in_tine = |y: f64| tines.iter().any(|&(a, b)| y > a && y < b);
        let mesh = extrude(&section, &ys, |seg, y_mid| {
            section.full_width[seg] || in_tine(y_mid)
        })?;
        let smooth_angle = DEFAULT_SMOOTH_ANGLE.max(SMOOTH_KINK_FACTOR * kink);
        let mesh = mesh.with_smooth_angle(smooth_angle);
        let (rear_x, rear_lip_z) = *section.points.last().unwrap_or(&(self.edge_x, -self.depth));
        let pivot = Vec3::new(self.edge_x - self.pivot_behind_edge, 0.0, self.pivot_height);
        let description = format!(
            "{summary}; {}, digging {:.0} mm deep, edge at x = {:.3} m, rear lip at x = {:.3} m, \
             z = {:.1} mm; pivot at ({:.3}, 0, {:.3}) m; {} triangles",
            if width < self.working_width {
                format!("{width:.3} m strip of the {:.3} m tool", self.working_width)
            } else {
                format!("{width:.3} m wide")
            },
            self.depth * 1e3,
            self.edge_x,
            rear_x,
            rear_lip_z * 1e3,
            pivot.x,
            pivot.z,
            mesh.num_triangles()
        );
        Ok(ShovelMesh {
            mesh,
            pivot,
            cutting_edge_x: self.edge_x,
            working_width: width,
            lowest_z: -self.depth,
            rear_x,
            rear_lip_z,
            y_period: self.y_period(),
            smooth_angle,
            description,
        })
    }
}

/// Extrudes a section polyline along y over the grid lines `ys`, keeping the cells for which
/// `solid(segment, y_mid)` holds, and drops the vertices no kept cell uses.
fn extrude(
    section: &Section,
    ys: &[f64],
    solid: impl Fn(usize, f64) -> bool,
) -> Result<TriMesh, MeshError> {
    let (ni, nj) = (section.points.len(), ys.len());
    let grid = |i: usize, j: usize| (i * nj + j) as u32;
    let mut grid_tris = Vec::new();
    for i in 0..ni - 1 {
        for j in 0..nj - 1 {
            if solid(i, 0.5 * (ys[j] + ys[j + 1])) {
                let (v00, v01) = (grid(i, j), grid(i, j + 1));
                let (v10, v11) = (grid(i + 1, j), grid(i + 1, j + 1));
                // i runs rearward and j towards +y, so this winding gives normals with n_z > 0.
                grid_tris.push([v00, v01, v11]);
                grid_tris.push([v00, v11, v10]);
            }
        }
    }
    let mut index = vec![u32::MAX; ni * nj];
    let mut vertices = Vec::new();
    let triangles = grid_tris
        .iter()
        .map(|t| {
            t.map(|g| {
                let slot = &mut index[g as usize];
                if *slot == u32::MAX {
                    let (i, j) = (g as usize / nj, g as usize % nj);
                    let (x, z) = section.points[i];
                    *slot = vertices.len() as u32;
                    vertices.push(Vec3::new(x, ys[j], z));
                }
                *slot
            })
        })
        .collect();
    TriMesh::new(vertices, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::closest_point_on_triangle;
    use std::io::Cursor;

    fn bbox(m: &TriMesh) -> (Vec3, Vec3) {
        let v = m.vertices();
        v.iter()
            .fold((v[0], v[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)))
    }

    fn fork_of(m: &ShovelSpec) -> &ForkSpec {
        match &m.shape {
            ShovelShape::Fork(f) => f,
            _ => panic!("not a fork"),
        }
    }

    fn specs() -> Vec<ShovelSpec> {
        let mut rear = ShovelSpec::fork();
        if let ShovelShape::Fork(f) = &mut rear.shape {
            f.crossbar = CrossbarPosition::Rear;
        }
        let mut odd = ShovelSpec::fork();
        odd.working_width = 1.5;
        if let ShovelShape::Fork(f) = &mut odd.shape {
            f.tine_count = 15;
        }
        let mut no_share = ShovelSpec::s_shaped();
        if let ShovelShape::SShaped(s) = &mut no_share.shape {
            s.share_length = 0.0;
        }
        vec![
            ShovelSpec::fork(),
            rear,
            odd,
            ShovelSpec::s_shaped(),
            no_share,
        ]
    }

    #[test]
    fn default_dimensions_match_the_documented_table() {
        let f = ShovelSpec::fork().build().unwrap();
        assert!((f.rear_lip_z - (-0.2 + 0.5 * 23f64.to_radians().sin())).abs() < 1e-12);
        assert!((f.rear_lip_z + 0.0046).abs() < 1e-4, "{}", f.rear_lip_z);
        assert!((f.rear_x + 0.460).abs() < 1e-3, "{}", f.rear_x);
        assert_eq!(f.y_period, Some(0.1));
        let s = ShovelSpec::s_shaped().build().unwrap();
        assert!((s.rear_x + 0.471).abs() < 1e-3, "{}", s.rear_x);
        assert_eq!(s.rear_lip_z, 0.0);
        assert_eq!(s.y_period, None);
        // Section length: share + R1 Δ1 + R2 Δ2 with the closed-form steepest angle.
        let (a0, a1) = (12f64.to_radians(), 10f64.to_radians());
        let rise = 0.2 - 0.08 * a0.sin();
        let am = ((0.5 * a0.cos() + 0.4 * a1.cos() - rise) / 0.9).acos();
        assert!((am.to_degrees() - 39.0).abs() < 0.1, "{}", am.to_degrees());
        let len = 0.08 + 0.5 * (am - a0) + 0.4 * (am - a1);
        assert!((len - 0.518).abs() < 1e-3, "{len}");
        println!("{}\n{}", f.description, s.description);
    }

    #[test]
    fn bounding_boxes_match_the_parameters() {
        for spec in specs() {
            let sm = spec.build().unwrap();
            let (lo, hi) = bbox(&sm.mesh);
            let w = spec.working_width;
            assert!((lo.y + w / 2.0).abs() < 1e-12 && (hi.y - w / 2.0).abs() < 1e-12);
            assert!((hi.x - spec.edge_x).abs() < 1e-12, "{hi:?}");
            assert!((lo.z + spec.depth).abs() < 1e-12, "{lo:?}");
            assert!((lo.x - sm.rear_x).abs() < 1e-12 && (hi.z - sm.rear_lip_z).abs() < 1e-12);
            assert_eq!((sm.cutting_edge_x, sm.lowest_z), (hi.x, lo.z));
            assert_eq!(sm.working_width, w);
            match &spec.shape {
                ShovelShape::Fork(f) => {
                    let a = f.rake_deg.to_radians();
                    assert!((hi.x - lo.x - f.length * a.cos()).abs() < 1e-12);
                    assert!((hi.z - lo.z - f.length * a.sin()).abs() < 1e-12);
                }
                ShovelShape::SShaped(s) => {
                    assert!((hi.z - s.rear_lip_z).abs() < 1e-12);
                    // Section length measured along the mesh polyline at y = 0 ~ analytic.
                    let mut pts: Vec<Vec3> = sm
                        .mesh
                        .vertices()
                        .iter()
                        .filter(|p| (p.y - lo.y).abs() < 1e-12)
                        .copied()
                        .collect();
                    pts.sort_by(|a, b| b.x.total_cmp(&a.x));
                    let poly: f64 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
                    let (a0, a1) = (s.share_rake_deg.to_radians(), s.exit_angle_deg.to_radians());
                    let rise = s.rear_lip_z + spec.depth - s.share_length * a0.sin();
                    let (r1, r2) = (s.concave_radius, s.convex_radius);
                    let am = ((r1 * a0.cos() + r2 * a1.cos() - rise) / (r1 + r2)).acos();
                    let arc = s.share_length + r1 * (am - a0) + r2 * (am - a1);
                    // Chords are shorter than arcs by at most ~ h² / (24 R²) relative.
                    assert!(
                        poly < arc + 1e-12 && poly > arc * (1.0 - 1e-3),
                        "{poly} {arc}"
                    );
                }
            }
        }
    }

    #[test]
    fn meshes_are_one_connected_consistently_wound_piece_with_good_triangles() {
        for spec in specs() {
            let m = spec.build().unwrap().mesh;
            assert_eq!(m.connected_components(), 1);
            assert_eq!(m.non_manifold_edges().count(), 0);
            assert_eq!(m.misoriented_edges(), 0);
            for (t, n) in m.face_normals().iter().enumerate() {
                assert!(
                    n.z > 0.0 && n.x > 0.0 && n.y.abs() < 1e-12,
                    "triangle {t}: {n:?}"
                );
            }
            for tri in m.triangles() {
                let [a, b, c] = tri.map(|i| m.vertices()[i as usize]);
                let l = [(b - a).norm(), (c - b).norm(), (a - c).norm()];
                let lmax = l[0].max(l[1]).max(l[2]);
                assert!(lmax <= spec.max_edge + 1e-12, "edge {lmax}");
                // Area relative to the longest edge squared: a right triangle of aspect 1:4
                // gives 0.1; far from degenerate.
                let q = (b - a).cross(&(c - a)).norm() / 2.0 / (lmax * lmax);
                assert!(q > 0.05, "sliver {q}");
            }
            // No unused vertices.
            let mut used = vec![false; m.num_vertices()];
            m.triangles()
                .iter()
                .flatten()
                .for_each(|&i| used[i as usize] = true);
            assert!(used.iter().all(|&u| u));
        }
    }

    #[test]
    fn fork_has_the_tines_and_gaps_of_its_parameters() {
        let spec = ShovelSpec::fork();
        let f = fork_of(&spec);
        let sm = spec.build().unwrap();
        let m = &sm.mesh;
        let a = f.rake_deg.to_radians();
        // A line across y along the tine region: covered length = count × tine width.
        let s_probe = 0.3;
        let (x, z) = (-s_probe * a.cos(), -0.2 + s_probe * a.sin());
        let area: f64 = m
            .triangles()
            .iter()
            .map(|t| {
                let [p, q, r] = t.map(|i| m.vertices()[i as usize]);
                (q - p).cross(&(r - p)).norm() / 2.0
            })
            .sum();
        let expect = 1.6 * f.crossbar_length
            + f.tine_count as f64 * f.tine_width * (f.length - f.crossbar_length);
        assert!((area - expect).abs() < 1e-9, "{area} {expect}");
        let mut covered = 0.0;
        // Samples at odd multiples of 0.25 mm never fall on a tine edge (whole mm), so each
        // tine gets exactly 120 samples.
        let n = 3200;
        for k in 0..n {
            let y = -0.8 + 1.6 * (k as f64 + 0.5) / n as f64;
            let p = Vec3::new(x, y, z);
            let on = m.triangles().iter().any(|t| {
                let [a, b, c] = t.map(|i| m.vertices()[i as usize]);
                (closest_point_on_triangle(p, a, b, c).0 - p).norm() < 1e-9
            });
            if on {
                covered += 1.6 / n as f64;
            }
        }
        assert!((covered - 16.0 * 0.06).abs() < 1e-9, "{covered}");
        // The gap between the two middle tines is open at the probe line.
        let gap = Vec3::new(x, 0.0, z);
        let d = m
            .triangles()
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices()[i as usize]);
                (closest_point_on_triangle(gap, a, b, c).0 - gap).norm()
            })
            .fold(f64::INFINITY, f64::min);
        assert!((d - 0.02).abs() < 1e-9, "{d}");
    }

    #[test]
    fn cutting_edge_is_the_front_and_lowest_line() {
        for spec in specs() {
            let sm = spec.build().unwrap();
            let v = sm.mesh.vertices();
            let front: Vec<&Vec3> = v
                .iter()
                .filter(|p| p.x > sm.cutting_edge_x - 1e-12)
                .collect();
            let low: Vec<&Vec3> = v.iter().filter(|p| p.z < sm.lowest_z + 1e-12).collect();
            // The frontmost vertices are exactly the lowest ones.
            assert_eq!(front, low);
            assert!(front.iter().all(|p| (p.z + spec.depth).abs() < 1e-12));
            assert!(v.iter().all(|p| p.x <= sm.cutting_edge_x + 1e-12));
            // The surface rises monotonically rearward: z is a decreasing function of x.
            let mut pts: Vec<&Vec3> = v.iter().collect();
            pts.sort_by(|a, b| b.x.total_cmp(&a.x));
            for w in pts.windows(2) {
                if w[1].x < w[0].x - 1e-12 {
                    assert!(w[1].z > w[0].z, "{:?} {:?}", w[0], w[1]);
                }
            }
            // Pivot above the surface and behind the edge.
            assert!(sm.pivot.z > 0.0 && sm.pivot.x < sm.cutting_edge_x && sm.pivot.y == 0.0);
            // The fork's front line is continuous across the width only with a front crossbar.
            if let ShovelShape::Fork(f) = &spec.shape {
                let span: f64 = front.len() as f64;
                match f.crossbar {
                    CrossbarPosition::Front => assert!(span > 60.0),
                    CrossbarPosition::Rear => {
                        assert!(front.iter().all(|p| {
                            let pitch = spec.working_width / f.tine_count as f64;
                            let u = (p.y + spec.working_width / 2.0) / pitch;
                            ((u - u.floor() - 0.5).abs() * pitch) <= f.tine_width / 2.0 + 1e-12
                        }))
                    }
                }
            }
        }
    }

    #[test]
    fn rake_measured_from_the_mesh_equals_the_parameter() {
        for rake in [20.0, 23.0, 25.0] {
            let mut spec = ShovelSpec::fork();
            if let ShovelShape::Fork(f) = &mut spec.shape {
                f.rake_deg = rake;
            }
            let m = spec.build().unwrap().mesh;
            for n in m.face_normals() {
                assert!((n.z.acos().to_degrees() - rake).abs() < 1e-9);
            }
            // And after the f32 of STL.
            let mut buf = Vec::new();
            m.write_stl(&mut buf).unwrap();
            let back = TriMesh::read_stl(&mut Cursor::new(&buf)).unwrap();
            for n in back.face_normals() {
                assert!((n.z.acos().to_degrees() - rake).abs() < 1e-4);
            }
        }
        // S-shovel: the share facets carry the share rake, the last facets the exit angle's
        // neighbourhood, and the steepest facet the closed-form angle.
        let spec = ShovelSpec::s_shaped();
        let sm = spec.build().unwrap();
        let m = &sm.mesh;
        let angle = |t: usize| m.face_normals()[t].z.acos().to_degrees();
        let centroid_x = |t: usize| {
            m.triangles()[t]
                .iter()
                .map(|&i| m.vertices()[i as usize].x)
                .sum::<f64>()
                / 3.0
        };
        let (a0, a1) = (12f64.to_radians(), 10f64.to_radians());
        let am = ((0.5 * a0.cos() + 0.4 * a1.cos() - (0.2 - 0.08 * a0.sin())) / 0.9)
            .acos()
            .to_degrees();
        let share_end = -0.08 * a0.cos();
        let mut steepest: f64 = 0.0;
        for t in 0..m.num_triangles() {
            if centroid_x(t) > share_end {
                assert!((angle(t) - 12.0).abs() < 1e-9, "{}", angle(t));
            } else {
                // The arcs turn from 12° up to αm and back down to the 10° exit.
                assert!(angle(t) > 10.0 && angle(t) < am, "{}", angle(t));
            }
            steepest = steepest.max(angle(t));
        }
        // Facets are chords, so they miss an end angle by half a facet's turn, which is less
        // than the largest kink (and so than the smooth angle).
        let half_turn = sm.smooth_angle.to_degrees();
        assert!(
            steepest < am && steepest > am - half_turn,
            "{steepest} {am}"
        );
        let rear = (0..m.num_triangles())
            .min_by(|&a, &b| centroid_x(a).total_cmp(&centroid_x(b)))
            .unwrap();
        assert!(
            angle(rear) > 10.0 && angle(rear) < 10.0 + half_turn,
            "{}",
            angle(rear)
        );
        // The smooth angle covers every facet kink.
        assert!(sm.smooth_angle > 1.0f64.to_radians() && sm.smooth_angle < 5f64.to_radians());
    }

    fn distance_to_mesh(p: Vec3, m: &TriMesh) -> f64 {
        m.triangles()
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices()[i as usize]);
                (closest_point_on_triangle(p, a, b, c).0 - p).norm()
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn strips_are_exact_pieces_of_the_full_tool() {
        let cases: Vec<(ShovelSpec, Vec<f64>)> = vec![
            (ShovelSpec::fork(), vec![0.1, 0.2, 0.3, 0.4, 1.6]),
            (specs()[1].clone(), vec![0.1, 0.2]),
            (specs()[2].clone(), vec![0.1, 0.2, 0.3]),
            (ShovelSpec::s_shaped(), vec![0.05, 0.137, 0.2, 1.6]),
        ];
        for (spec, widths) in cases {
            let full = spec.build().unwrap();
            for w in widths {
                let strip = spec.strip(w).unwrap();
                let (lo, hi) = bbox(&strip.mesh);
                assert!((hi.y - lo.y - w).abs() < 1e-12 && (hi.y + lo.y).abs() < 1e-12);
                assert_eq!(strip.working_width, w);
                assert_eq!(strip.mesh.connected_components(), 1);
                assert_eq!(strip.pivot, full.pivot);
                assert_eq!(
                    (strip.cutting_edge_x, strip.lowest_z, strip.rear_lip_z),
                    (full.cutting_edge_x, full.lowest_z, full.rear_lip_z)
                );
                for p in strip.mesh.vertices() {
                    let d = distance_to_mesh(*p, &full.mesh);
                    assert!(
                        d < 1e-9,
                        "strip {w}: vertex {p:?} is {d} m off the full tool"
                    );
                }
                // Every strip triangle's centroid is on the full tool too (no strip facet
                // bridges a gap of the full tool).
                for t in strip.mesh.triangles() {
                    let c = t
                        .iter()
                        .map(|&i| strip.mesh.vertices()[i as usize])
                        .sum::<Vec3>()
                        / 3.0;
                    assert!(distance_to_mesh(c, &full.mesh) < 1e-9);
                }
                // Area per width is the full tool's: forces scale with width.
                let area = |m: &TriMesh| -> f64 {
                    m.triangles()
                        .iter()
                        .map(|t| {
                            let [a, b, c] = t.map(|i| m.vertices()[i as usize]);
                            (b - a).cross(&(c - a)).norm() / 2.0
                        })
                        .sum()
                };
                let per_width = area(&strip.mesh) / w;
                let full_per_width = area(&full.mesh) / spec.working_width;
                assert!((per_width / full_per_width - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn bad_strip_widths_are_clear_errors() {
        let spec = ShovelSpec::fork();
        for w in [0.15, 0.05, 0.25000001] {
            let err = spec.strip(w).unwrap_err();
            assert!(
                matches!(err, ShovelError::StripNotWholePitches { .. }),
                "{w}: {err}"
            );
            let msg = err.to_string();
            assert!(
                msg.contains("whole number of pitches") && msg.contains("0.1 m"),
                "{msg}"
            );
        }
        for w in [0.0, -0.1, 1.7, f64::NAN] {
            assert!(matches!(spec.strip(w), Err(ShovelError::StripWidth { .. })));
        }
        // Widths from arithmetic round-off still count as whole pitches.
        assert!(spec.strip(0.1 * 3.0).is_ok());
    }

    #[test]
    fn invalid_parameters_name_the_field() {
        let name_of = |spec: ShovelSpec| match spec.build() {
            Err(ShovelError::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        let mut s = ShovelSpec::fork();
        s.depth = -0.1;
        assert_eq!(name_of(s), "depth");
        let mut s = ShovelSpec::fork();
        s.max_edge = 0.0;
        assert_eq!(name_of(s), "max_edge");
        let mut s = ShovelSpec::fork();
        if let ShovelShape::Fork(f) = &mut s.shape {
            f.tine_width = 0.1;
        }
        assert_eq!(name_of(s), "tine_width");
        let mut s = ShovelSpec::fork();
        if let ShovelShape::Fork(f) = &mut s.shape {
            f.crossbar_length = 0.5;
        }
        assert_eq!(name_of(s), "crossbar_length");
        let mut s = ShovelSpec::s_shaped();
        if let ShovelShape::SShaped(p) = &mut s.shape {
            p.exit_angle_deg = f64::NAN;
        }
        assert_eq!(name_of(s), "exit_angle_deg");
        // A rear lip the arcs cannot reach is a section error with a hint.
        for (lip, hint) in [(-0.19, "too small"), (1.0, "too large")] {
            let mut s = ShovelSpec::s_shaped();
            if let ShovelShape::SShaped(p) = &mut s.shape {
                p.rear_lip_z = lip;
            }
            let err = s.build().unwrap_err();
            assert!(
                matches!(&err, ShovelError::Section(m) if m.contains(hint)),
                "{err}"
            );
        }
    }

    #[test]
    fn stl_round_trip_keeps_the_triangles() {
        for spec in specs() {
            let sm = spec.build().unwrap();
            let mut buf = Vec::new();
            sm.mesh.write_stl(&mut buf).unwrap();
            let back = TriMesh::read_stl(&mut Cursor::new(&buf)).unwrap();
            assert_eq!(back.num_triangles(), sm.mesh.num_triangles());
            assert_eq!(back.num_vertices(), sm.mesh.num_vertices());
            assert_eq!(back.connected_components(), 1);
        }
    }

    #[test]
    fn spec_reads_from_toml_with_defaults_and_rejects_unknown_fields() {
        let spec: ShovelSpec =
            toml::from_str("depth = 0.25\n[shape]\nkind = \"s-shaped\"\nrear_lip_z = 0.02\n")
                .unwrap();
        assert_eq!(spec.depth, 0.25);
        assert_eq!(spec.working_width, 1.6);
        match &spec.shape {
            ShovelShape::SShaped(s) => {
                assert_eq!(s.rear_lip_z, 0.02);
                assert_eq!(s.concave_radius, 0.5);
            }
            other => panic!("{other:?}"),
        }
        let sm = spec.build().unwrap();
        assert!((sm.lowest_z + 0.25).abs() < 1e-12 && sm.rear_lip_z == 0.02);
        let fork: ShovelSpec =
            toml::from_str("[shape]\nkind = \"fork\"\ntine_count = 8\ncrossbar = \"rear\"\n")
                .unwrap();
        assert_eq!(fork_of(&fork).tine_count, 8);
        assert_eq!(fork_of(&fork).crossbar, CrossbarPosition::Rear);
        assert_eq!(fork.y_period(), Some(0.2));
        assert_eq!(
            toml::from_str::<ShovelSpec>("").unwrap(),
            ShovelSpec::fork()
        );
        for bad in [
            "dpeth = 0.2",
            "[shape]\nkind = \"fork\"\ntines = 8\n",
            "[shape]\nkind = \"s-shaped\"\nrake_deg = 8\n",
            "[shape]\nkind = \"spoon\"\n",
        ] {
            assert!(toml::from_str::<ShovelSpec>(bad).is_err(), "{bad}");
        }
        // Serialising and reading back gives the same spec.
        for spec in specs() {
            let text = toml::to_string(&spec).unwrap();
            assert_eq!(toml::from_str::<ShovelSpec>(&text).unwrap(), spec, "{text}");
        }
    }
}
