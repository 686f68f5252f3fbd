//! Triangle meshes for walls and tools: welded topology, STL input/output, and sphere–mesh
//! contact detection with feature deduplication.
//!
//! # Topology
//! [`TriMesh`] stores welded vertices, triangles as vertex-index triples, unit face normals of
//! the reference geometry, the unique edges, and the adjacency maps triangle → edges,
//! edge → triangles and vertex → triangles. Meshes are moved by the engine passing the current
//! vertex positions to the queries, so the topology is built once and never changes.
//!
//! # Contact deduplication
//! A sphere touching a tessellated surface is near several triangles at once. Taking one contact
//! per triangle would double the force wherever a sphere crosses a shared edge or vertex of a
//! flat or convex surface. [`TriMesh::sphere_contacts`] therefore classifies the closest point of
//! every candidate triangle as lying on a face, an edge or a vertex of the mesh, and keeps:
//!
//! 1. every **face** contact;
//! 2. an **edge** contact only if no triangle adjacent to that edge produced a face contact and
//!    that edge has not been reported yet;
//! 3. a **vertex** contact only if no triangle touching that vertex produced a face contact, no
//!    edge touching that vertex produced a kept edge contact, and that vertex has not been
//!    reported yet.
//!
//! Three refinements make the rule hold in floating point and on real meshes:
//!
//! * **Snapping.** A closest point within `snap = min(1e-6 × radius, 1e-3 × shortest mesh edge)`
//!   of a vertex is labelled with that vertex, else within `snap` of an edge with that edge.
//!   Without it, round-off can make two coplanar neighbours both report a face contact for a
//!   sphere exactly above their shared edge (two contacts, double force). Snapping changes only
//!   the label used for deduplication, never the reported point, normal or distance.
//! * **Local-minimum guard.** An edge (vertex) contact is also dropped if another triangle
//!   adjacent to that edge (touching that vertex) reports a different feature at a strictly
//!   smaller distance. Such a contact is not a local minimum of the distance to the surface.
//!   Rules 2 and 3 only look at a feature's own triangles, so without the guard every triangle
//!   farther out whose closest point falls on one of its edges adds a spurious contact: a sphere
//!   of radius 2.5 triangle sizes over a flat grid got 16 contacts, and a fan with angles below
//!   90° gives extra contacts even for small spheres. The guard never removes the overall
//!   closest contact, so a sphere within range always gets at least one contact.
//! * **Smooth kinks.** Two face contacts from triangles sharing a vertex whose normals differ by
//!   less than the smooth angle ([`DEFAULT_SMOOTH_ANGLE`], see [`TriMesh::with_smooth_angle`])
//!   are one contact: only the nearer is kept. STL stores f32, so a "flat" plate has kinks of
//!   ~1e-6 rad, and over a slightly concave kink a sphere lies over both faces at once.
//!
//! When several triangles report the same edge or vertex, the one whose own closest point was
//! interior (face before edge before vertex), then the nearest, is reported, so its point and
//! normal are the exact ones.
//!
//! Consequences: one contact with the plate normal for a sphere anywhere over a flat plate
//! (including exactly over shared edges and vertices); one edge/vertex contact beyond a convex
//! edge/corner; two face contacts in a concave corner. On a concave tessellated curved surface
//! (inside of a drum) whose facet angle exceeds the smooth angle, a sphere near a shared edge is
//! over both faces and gets two slightly different face contacts, as rule 1 demands.

use nalgebra::Vector3;
use std::collections::HashMap;
use std::io::{Read, Seek, Write};

type Vec3 = Vector3<f64>;

/// Relative (to the sphere radius) tolerance for labelling a closest point as an edge or vertex.
const SNAP_RADIUS_REL: f64 = 1e-6;
/// Cap on the snapping tolerance relative to the shortest mesh edge, so tiny triangles keep
/// distinguishable features.
const SNAP_EDGE_REL: f64 = 1e-3;
/// A triangle is degenerate when |ab × ac| is below this fraction of its longest edge squared
/// (collinear to within round-off), because its normal is then meaningless.
const DEGENERATE_REL: f64 = 1e-14;
/// Default largest kink (rad) between neighbouring faces that still counts as one smooth
/// surface: covers the f32 rounding of STL coordinates, far below any modelled corner.
pub const DEFAULT_SMOOTH_ANGLE: f64 = 1e-3;
/// Weld tolerance of [`TriMesh::read_stl`] relative to the bounding-box diagonal.
const STL_WELD_REL: f64 = 1e-9;

/// Errors from building, reading or writing a mesh.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The STL input has zero bytes.
    #[error("STL file is empty: check the path or re-export the mesh")]
    EmptyFile,
    /// The mesh or file contains no triangles.
    #[error("STL file has no triangles: export a mesh with at least one facet")]
    NoTriangles,
    /// The input is neither parseable ASCII STL nor well-formed binary STL.
    #[error("could not parse STL: {0}; re-export the mesh as ASCII or binary STL")]
    Parse(String),
    /// A binary STL whose length does not match its triangle count.
    #[error(
        "binary STL size mismatch: the header announces {count} triangles ({expected} bytes) but \
         the file has {actual} bytes; the file is truncated or not an STL, re-export it"
    )]
    SizeMismatch {
        /// Triangle count in the header.
        count: u32,
        /// Length implied by the count.
        expected: u64,
        /// Actual length.
        actual: u64,
    },
    /// Reading the input failed at the I/O level.
    #[error("could not read STL: {0}")]
    Read(#[source] std::io::Error),
    /// Writing the output failed at the I/O level.
    #[error("could not write STL: {0}")]
    Write(#[source] std::io::Error),
    /// A vertex coordinate is NaN or infinite.
    #[error(
        "vertex {vertex} has a non-finite coordinate: fix the exporter or the transform that \
         produced it"
    )]
    NonFiniteVertex {
        /// Index of the vertex.
        vertex: usize,
    },
    /// A triangle-soup corner coordinate is NaN or infinite.
    #[error(
        "triangle {triangle} corner {corner} has a non-finite coordinate: fix the exporter or \
         the transform that produced it"
    )]
    NonFiniteCorner {
        /// Index of the triangle.
        triangle: usize,
        /// Corner 0, 1 or 2.
        corner: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {index} but the mesh has only {num_vertices} \
         vertices: fix the index list"
    )]
    IndexOutOfRange {
        /// Index of the triangle.
        triangle: usize,
        /// The offending vertex index.
        index: u32,
        /// Number of vertices supplied.
        num_vertices: usize,
    },
    /// A triangle has (numerically) zero area, so it has no normal.
    #[error("triangle {triangle} is degenerate (zero area): remove it or re-export the mesh")]
    Degenerate {
        /// Index of the triangle (the facet index for STL input).
        triangle: usize,
    },
    /// Two triangles use the same three vertices; both would push on a sphere.
    #[error(
        "triangle {triangle} duplicates triangle {first} (same three vertices): remove the \
         duplicate facet, it would double the contact force"
    )]
    DuplicateTriangle {
        /// Index of the later copy.
        triangle: usize,
        /// Index of the first copy.
        first: usize,
    },
    /// The weld tolerance is negative or not finite.
    #[error("weld tolerance {0} is invalid: pass a finite distance in metres >= 0")]
    InvalidTolerance(f64),
    /// More vertices, triangles or edges than a `u32` index can address.
    #[error("mesh has too many {what} ({count}) for u32 indices: split the mesh")]
    TooLarge {
        /// What overflowed.
        what: &'static str,
        /// How many there are.
        count: usize,
    },
    /// A coordinate does not fit in the f32 of binary STL.
    #[error("vertex {vertex} does not fit in binary STL's f32: rescale the mesh before writing")]
    NotRepresentable {
        /// Index of the vertex.
        vertex: usize,
    },
}

/// Mesh feature a contact point lies on (ids are triangle, edge and vertex indices).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// Interior of triangle `t`.
    Face(u32),
    /// Interior of edge `e` (see [`TriMesh::edges`]).
    Edge(u32),
    /// Vertex `v`.
    Vertex(u32),
}

/// One deduplicated sphere–mesh contact.
#[derive(Clone, Copy, Debug)]
pub struct MeshContact {
    /// Closest point on the mesh.
    pub point: Vec3,
    /// Unit vector from `point` to the sphere centre (so either face of a plate works).
    pub normal: Vec3,
    /// |centre − point|; the overlap is `radius − distance`.
    pub distance: f64,
    /// Feature the point lies on, after snapping (see the module docs).
    pub feature: Feature,
    /// Triangle that produced the contact.
    pub triangle: u32,
}

/// Voronoi region of a triangle containing the closest point (corners a, b, c = 0, 1, 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TriRegion {
    /// Interior of the triangle.
    Face,
    /// Edge 0: a–b, 1: b–c, 2: c–a.
    Edge(u8),
    /// Corner 0: a, 1: b, 2: c.
    Vertex(u8),
}

/// Closest point on triangle (a,b,c) to p and the region it lies in (Ericson, Real-Time
/// Collision Detection §5.1.5). Degenerate triangles fall back to the closest edge.
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, TriRegion) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, TriRegion::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, TriRegion::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 && d1 - d3 > 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, TriRegion::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, TriRegion::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 && d2 - d6 > 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, TriRegion::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    let e4 = d4 - d3;
    let e5 = d5 - d6;
    if va <= 0.0 && e4 >= 0.0 && e5 >= 0.0 && e4 + e5 > 0.0 {
        let w = e4 / (e4 + e5);
        return (b + (c - b) * w, TriRegion::Edge(1));
    }
    let sum = va + vb + vc;
    if sum > 0.0 && sum.is_finite() {
        let v = vb / sum;
        let w = vc / sum;
        return (a + ab * v + ac * w, TriRegion::Face);
    }
    // Only reachable for (near-)degenerate input, where the face region has no interior.
    closest_on_degenerate(p, [a, b, c])
}

fn closest_on_degenerate(p: Vec3, q: [Vec3; 3]) -> (Vec3, TriRegion) {
    let mut best = (q[0], TriRegion::Vertex(0));
    let mut best_d2 = f64::INFINITY;
    for k in 0..3 {
        let (x, s) = closest_on_segment(p, q[k], q[(k + 1) % 3]);
        let d2 = (p - x).norm_squared();
        if d2 < best_d2 {
            best_d2 = d2;
            best = match s {
                Seg::Start => (x, TriRegion::Vertex(k as u8)),
                Seg::End => (x, TriRegion::Vertex(((k + 1) % 3) as u8)),
                Seg::Inside => (x, TriRegion::Edge(k as u8)),
            };
        }
    }
    best
}

enum Seg {
    Start,
    Inside,
    End,
}

fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> (Vec3, Seg) {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = (p - a).dot(&ab);
    if t <= 0.0 || l2 <= 0.0 {
        (a, Seg::Start)
    } else if t >= l2 {
        (b, Seg::End)
    } else {
        (a + ab * (t / l2), Seg::Inside)
    }
}

/// Welded triangle mesh with edge/vertex topology; immutable after construction.
#[derive(Clone, Debug)]
pub struct TriMesh {
    vertices: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    normals: Vec<Vec3>,
    edges: Vec<[u32; 2]>,
    tri_edges: Vec<[u32; 3]>,
    edge_tri_start: Vec<u32>,
    edge_tri: Vec<u32>,
    vert_tri_start: Vec<u32>,
    vert_tri: Vec<u32>,
    min_edge: f64,
    smooth_cos: f64,
}

/// Compressed adjacency lists: `start[i]..start[i+1]` indexes `items` for key i.
fn csr(n: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; n + 1];
    for (k, _) in pairs.clone() {
        start[k as usize + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; start[n] as usize];
    for (k, v) in pairs {
        items[fill[k as usize] as usize] = v;
        fill[k as usize] += 1;
    }
    (start, items)
}

impl TriMesh {
    /// Build from indexed vertices; validates indices, rejects NaN/inf coordinates, degenerate
    /// (zero-area) triangles and duplicated triangles.
    pub fn new(vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        if vertices.len() > u32::MAX as usize {
            return Err(MeshError::TooLarge {
                what: "vertices",
                count: vertices.len(),
            });
        }
        // Edge count can reach 3 × triangles, and all ids must fit below u32::MAX.
        if triangles.len() > (u32::MAX / 3) as usize {
            return Err(MeshError::TooLarge {
                what: "triangles",
                count: triangles.len(),
            });
        }
        if let Some(v) = vertices
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
        {
            return Err(MeshError::NonFiniteVertex { vertex: v });
        }
        let nv = vertices.len();
        let mut normals = Vec::with_capacity(triangles.len());
        let mut min_edge = f64::INFINITY;
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= nv) {
                return Err(MeshError::IndexOutOfRange {
                    triangle: t,
                    index,
                    num_vertices: nv,
                });
            }
            let [a, b, c] = tri.map(|i| vertices[i as usize]);
            let cross = (b - a).cross(&(c - a));
            let l2 = [(b - a), (c - b), (a - c)].map(|e| e.norm_squared());
            let max_l2 = l2[0].max(l2[1]).max(l2[2]);
            let area2 = cross.norm();
            let has_normal = area2.is_finite() && area2 > DEGENERATE_REL * max_l2;
            if !has_normal {
                return Err(MeshError::Degenerate { triangle: t });
            }
            normals.push(cross / area2);
            min_edge = min_edge.min(l2[0].min(l2[1]).min(l2[2]).sqrt());
        }
        let mut seen: HashMap<[u32; 3], usize> = HashMap::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            let mut key = *tri;
            key.sort_unstable();
            if let Some(&first) = seen.get(&key) {
                return Err(MeshError::DuplicateTriangle { triangle: t, first });
            }
            seen.insert(key, t);
        }
        let mut edge_id: HashMap<[u32; 2], u32> = HashMap::with_capacity(triangles.len() * 2);
        let mut edges = Vec::with_capacity(triangles.len() * 3 / 2 + 2);
        let mut tri_edges = Vec::with_capacity(triangles.len());
        for tri in &triangles {
            let mut te = [0u32; 3];
            for k in 0..3 {
                let (u, v) = (tri[k], tri[(k + 1) % 3]);
                let key = [u.min(v), u.max(v)];
                te[k] = *edge_id.entry(key).or_insert_with(|| {
                    edges.push(key);
                    (edges.len() - 1) as u32
                });
            }
            tri_edges.push(te);
        }
        let (edge_tri_start, edge_tri) = csr(
            edges.len(),
            tri_edges
                .iter()
                .enumerate()
                .flat_map(|(t, te)| te.iter().map(move |&e| (e, t as u32))),
        );
        let (vert_tri_start, vert_tri) = csr(
            nv,
            triangles
                .iter()
                .enumerate()
                .flat_map(|(t, tri)| tri.iter().map(move |&v| (v, t as u32))),
        );
        Ok(Self {
            vertices,
            triangles,
            normals,
            edges,
            tri_edges,
            edge_tri_start,
            edge_tri,
            vert_tri_start,
            vert_tri,
            min_edge,
            smooth_cos: DEFAULT_SMOOTH_ANGLE.cos(),
        })
    }

    /// Build from a triangle soup, welding vertices at most `weld_tol` (m) apart so shared edges
    /// are found; triangle order is kept, so error indices refer to the soup.
    pub fn from_soup(tris: &[[Vec3; 3]], weld_tol: f64) -> Result<Self, MeshError> {
        if !(weld_tol >= 0.0 && weld_tol.is_finite()) {
            return Err(MeshError::InvalidTolerance(weld_tol));
        }
        if tris.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        if tris.len() > (u32::MAX / 3) as usize {
            return Err(MeshError::TooLarge {
                what: "triangles",
                count: tris.len(),
            });
        }
        let mut max_abs = 0.0f64;
        for (t, tri) in tris.iter().enumerate() {
            for (k, p) in tri.iter().enumerate() {
                if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                    return Err(MeshError::NonFiniteCorner {
                        triangle: t,
                        corner: k,
                    });
                }
                max_abs = max_abs.max(p.amax());
            }
        }
        // Cells at least `weld_tol` wide so every weld partner is in the 27-cell neighbourhood;
        // the floor keeps cell indices far from i64 saturation for tiny tolerances.
        let cell = weld_tol
            .max(max_abs * 2f64.powi(-40))
            .max(f64::MIN_POSITIVE);
        let key = |p: &Vec3| {
            [
                (p.x / cell).floor() as i64,
                (p.y / cell).floor() as i64,
                (p.z / cell).floor() as i64,
            ]
        };
        let mut head: HashMap<[i64; 3], u32> = HashMap::with_capacity(tris.len() * 2);
        let mut next: Vec<u32> = Vec::new();
        let mut vertices: Vec<Vec3> = Vec::new();
        let mut triangles = Vec::with_capacity(tris.len());
        let tol2 = weld_tol * weld_tol;
        for tri in tris {
            let mut idx = [0u32; 3];
            for (k, p) in tri.iter().enumerate() {
                let kc = key(p);
                let mut best: Option<(f64, u32)> = None;
                for dz in -1..=1 {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            let nk = [kc[0] + dx, kc[1] + dy, kc[2] + dz];
                            let mut cur = head.get(&nk).copied().unwrap_or(u32::MAX);
                            while cur != u32::MAX {
                                let d2 = (vertices[cur as usize] - p).norm_squared();
                                let closer = match best {
                                    Some((bd, _)) => d2 < bd,
                                    None => true,
                                };
                                if d2 <= tol2 && closer {
                                    best = Some((d2, cur));
                                }
                                cur = next[cur as usize];
                            }
                        }
                    }
                }
                idx[k] = match best {
                    Some((_, v)) => v,
                    None => {
                        let v = vertices.len() as u32;
                        vertices.push(*p);
                        let old = head.insert(kc, v).unwrap_or(u32::MAX);
                        next.push(old);
                        v
                    }
                };
            }
            triangles.push(idx);
        }
        Self::new(vertices, triangles)
    }

    /// Read ASCII or binary STL (auto-detected; parsed by stl_io) and weld with a tolerance of
    /// 1e-9 × bounding-box diagonal. Facet normals in the file are ignored: winding decides.
    pub fn read_stl<R: Read + Seek>(reader: &mut R) -> Result<Self, MeshError> {
        let mut bytes = Vec::new();
        reader.read_to_end(&mut bytes).map_err(MeshError::Read)?;
        if bytes.is_empty() {
            return Err(MeshError::EmptyFile);
        }
        let len = bytes.len() as u64;
        let count = (bytes.len() >= 84)
            .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]));
        let expected = count.map(|n| 84 + 50 * n as u64);
        // Many exporters start binary headers with "solid" too; an exact size match is the
        // reliable tell, and blanking the word stops stl_io from trying ASCII on it.
        if expected == Some(len) {
            if bytes.starts_with(b"solid") {
                bytes[..5].fill(b' ');
            }
        } else {
            // stl_io wants the text to begin with "solid " exactly; accept a byte-order mark,
            // leading blank lines and a bare "solid" line as well.
            let body = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
            let skip = body.iter().take_while(|b| b.is_ascii_whitespace()).count();
            let Some(rest) = body[skip..].strip_prefix(b"solid") else {
                return Err(match (count, expected) {
                    (Some(count), Some(expected)) => MeshError::SizeMismatch {
                        count,
                        expected,
                        actual: len,
                    },
                    _ => MeshError::Parse(format!(
                        "{len} bytes is shorter than a binary STL header (84 bytes) and the \
                         text does not start with \"solid\""
                    )),
                });
            };
            bytes = [&b"solid "[..], rest].concat();
        }
        let mut cursor = std::io::Cursor::new(&bytes[..]);
        let iter =
            stl_io::create_stl_reader(&mut cursor).map_err(|e| MeshError::Parse(e.to_string()))?;
        let mut soup: Vec<[Vec3; 3]> = Vec::new();
        for (i, t) in iter.enumerate() {
            let t = t.map_err(|e| MeshError::Parse(format!("facet {i}: {e}")))?;
            soup.push(
                t.vertices
                    .map(|v| Vec3::new(v[0] as f64, v[1] as f64, v[2] as f64)),
            );
        }
        if soup.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for p in soup.iter().flatten() {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let diag = (hi - lo).norm();
        // A NaN/inf corner makes the diagonal non-finite; from_soup then names the corner.
        let tol = if diag.is_finite() {
            STL_WELD_REL * diag
        } else {
            0.0
        };
        Self::from_soup(&soup, tol)
    }

    /// Write the reference geometry as binary STL, with facet normals from the winding.
    pub fn write_stl<W: Write>(&self, w: &mut W) -> Result<(), MeshError> {
        let to32 = |v: &Vec3| [v.x as f32, v.y as f32, v.z as f32];
        if let Some(v) = self
            .vertices
            .iter()
            .position(|p| to32(p).iter().any(|c| !c.is_finite()))
        {
            return Err(MeshError::NotRepresentable { vertex: v });
        }
        let tris: Vec<stl_io::Triangle> = self
            .triangles
            .iter()
            .zip(&self.normals)
            .map(|(tri, n)| stl_io::Triangle {
                normal: stl_io::Normal::new(to32(n)),
                vertices: tri.map(|i| stl_io::Vertex::new(to32(&self.vertices[i as usize]))),
            })
            .collect();
        stl_io::write_stl(w, tris.iter()).map_err(MeshError::Write)
    }

    /// Set the largest angle (rad, clamped to [0, 1.5]) between the contact normals of two face
    /// contacts from triangles sharing a vertex for them to count as one contact (default
    /// [`DEFAULT_SMOOTH_ANGLE`]). Raise it to a few degrees for tessellated concave curved
    /// surfaces; keep it below the angle of any real groove or corner.
    pub fn with_smooth_angle(mut self, radians: f64) -> Self {
        let a = if radians.is_nan() {
            DEFAULT_SMOOTH_ANGLE
        } else {
            radians.clamp(0.0, 1.5)
        };
        self.smooth_cos = a.cos();
        self
    }

    /// Welded reference vertex positions.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// Triangles as vertex-index triples; the winding sets the face normal.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Unit face normals of the reference geometry (right-hand rule on the winding).
    pub fn face_normals(&self) -> &[Vec3] {
        &self.normals
    }

    /// Unique edges as vertex pairs (smaller index first).
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }

    /// Number of welded vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }

    /// Number of triangles.
    pub fn num_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// Number of unique edges.
    pub fn num_edges(&self) -> usize {
        self.edges.len()
    }

    /// Edge ids of triangle t (edge k joins corner k and corner (k+1)%3); `[u32::MAX; 3]` if t
    /// is out of range.
    pub fn triangle_edges(&self, t: u32) -> [u32; 3] {
        self.tri_edges
            .get(t as usize)
            .copied()
            .unwrap_or([u32::MAX; 3])
    }

    /// Triangles sharing edge e (1 for a boundary edge, 2 for an interior edge, more for
    /// non-manifold); empty if e is out of range.
    pub fn edge_triangles(&self, e: u32) -> &[u32] {
        slice_csr(&self.edge_tri_start, &self.edge_tri, e)
    }

    /// Triangles touching vertex v; empty if v is out of range or unused.
    pub fn vertex_triangles(&self, v: u32) -> &[u32] {
        slice_csr(&self.vert_tri_start, &self.vert_tri, v)
    }

    /// Edges used by exactly one triangle (the open rim of a plate; none for a closed solid).
    pub fn boundary_edges(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.edges.len() as u32).filter(|&e| self.edge_triangles(e).len() == 1)
    }

    /// Edges shared by more than two triangles, which usually indicate a modelling error.
    pub fn non_manifold_edges(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.edges.len() as u32).filter(|&e| self.edge_triangles(e).len() > 2)
    }

    /// Interior edges whose two triangles traverse them in the same direction, i.e. where the
    /// winding (and so the face-normal side) flips; 0 for a consistently oriented mesh.
    pub fn misoriented_edges(&self) -> usize {
        (0..self.edges.len() as u32)
            .filter(|&e| {
                let ts = self.edge_triangles(e);
                ts.len() == 2 && {
                    let [u, _] = self.edges[e as usize];
                    let forward = |t: u32| {
                        let k = self.tri_edges[t as usize]
                            .iter()
                            .position(|&x| x == e)
                            .unwrap_or(0);
                        self.triangles[t as usize][k] == u
                    };
                    forward(ts[0]) == forward(ts[1])
                }
            })
            .count()
    }

    /// Number of edge-connected pieces (triangles sharing an edge belong to the same piece).
    pub fn connected_components(&self) -> usize {
        let n = self.triangles.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(parent: &mut [u32], mut x: u32) -> u32 {
            while parent[x as usize] != x {
                parent[x as usize] = parent[parent[x as usize] as usize];
                x = parent[x as usize];
            }
            x
        }
        for e in 0..self.edges.len() as u32 {
            let ts = self.edge_triangles(e);
            for w in ts.windows(2) {
                let (a, b) = (find(&mut parent, w[0]), find(&mut parent, w[1]));
                if a != b {
                    parent[a as usize] = b;
                }
            }
        }
        (0..n as u32).filter(|&t| find(&mut parent, t) == t).count()
    }

    /// Axis-aligned bounding box (min, max) of the given vertex positions of triangle t; an empty
    /// box (+inf, −inf) if t or its vertices are out of range, so it overlaps nothing.
    pub fn triangle_aabb(&self, positions: &[Vec3], t: u32) -> (Vec3, Vec3) {
        match self.corners(positions, t) {
            Some([a, b, c]) => (a.inf(&b).inf(&c), a.sup(&b).sup(&c)),
            None => (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
        }
    }

    fn corners(&self, positions: &[Vec3], t: u32) -> Option<[Vec3; 3]> {
        let tri = self.triangles.get(t as usize)?;
        Some([
            *positions.get(tri[0] as usize)?,
            *positions.get(tri[1] as usize)?,
            *positions.get(tri[2] as usize)?,
        ])
    }

    /// Contacts of a sphere (centre, radius) with the candidate triangles, deduplicated so that
    /// a sphere touching several triangles of one locally smooth surface gets exactly one
    /// contact (rule in the module docs). `positions` are the current vertex positions, same
    /// indexing as `vertices()`. Appends to `out` (cleared first); contacts with
    /// distance >= radius are not reported. Out-of-range candidates are skipped, and a
    /// `positions` slice shorter than `vertices()` yields no contacts.
    pub fn sphere_contacts(
        &self,
        positions: &[Vec3],
        centre: Vec3,
        radius: f64,
        candidates: &[u32],
        out: &mut Vec<MeshContact>,
    ) {
        out.clear();
        if positions.len() < self.vertices.len() || radius.is_nan() || radius <= 0.0 {
            return;
        }
        let snap = (SNAP_RADIUS_REL * radius).min(SNAP_EDGE_REL * self.min_edge);
        // Until the final pass, `normal` carries bookkeeping instead of the normal, so the hot
        // path needs no scratch allocation: x = dimension of the triangle's own Voronoi region
        // (2 face, 1 edge, 0 vertex), y = 1 once the entry is dropped.
        for &t in candidates {
            let Some(q) = self.corners(positions, t) else {
                continue;
            };
            if out.iter().any(|c| c.triangle == t) {
                continue;
            }
            let (p, region) = closest_point_on_triangle(centre, q[0], q[1], q[2]);
            let distance = (centre - p).norm();
            // Written so that a NaN distance (NaN centre or positions) is out of range too.
            let in_range = distance < radius;
            if !in_range {
                continue;
            }
            let dim = match region {
                TriRegion::Face => 2.0,
                TriRegion::Edge(_) => 1.0,
                TriRegion::Vertex(_) => 0.0,
            };
            out.push(MeshContact {
                point: p,
                normal: Vec3::new(dim, 0.0, 0.0),
                distance,
                feature: self.snapped_feature(t, &q, p, region, snap),
                triangle: t,
            });
        }
        if out.len() > 1 {
            self.drop_face_contacts(out, centre);
            self.drop_edge_contacts(out);
            self.drop_vertex_contacts(out);
            out.retain(|c| c.normal.y == 0.0);
        }
        for c in out.iter_mut() {
            let face = self
                .corners(positions, c.triangle)
                .and_then(|[a, b, cc]| (b - a).cross(&(cc - a)).try_normalize(0.0))
                .unwrap_or(self.normals[c.triangle as usize]);
            let to_centre = centre - c.point;
            let n = to_centre / c.distance;
            c.normal = if c.normal.x == 2.0 {
                // In the face region centre − point is parallel to the face normal by
                // construction; the normal itself stays exact however deep the overlap.
                if to_centre.dot(&face) < 0.0 {
                    -face
                } else {
                    face
                }
            } else if c.distance > 0.0 && n.iter().all(|x| x.is_finite()) {
                n
            } else {
                // Centre exactly on an edge or vertex: no direction to it, use the face.
                face
            };
        }
    }

    /// Label the closest point `p` of triangle t with a mesh feature, snapping to vertices and
    /// edges within `snap` so that neighbours agree on points they share.
    fn snapped_feature(&self, t: u32, q: &[Vec3; 3], p: Vec3, r: TriRegion, snap: f64) -> Feature {
        let tri = self.triangles[t as usize];
        if let TriRegion::Vertex(k) = r {
            return Feature::Vertex(tri[k as usize]);
        }
        let s2 = snap * snap;
        let (mut best_k, mut best_d2) = (0, f64::INFINITY);
        for (k, x) in q.iter().enumerate() {
            let d2 = (p - x).norm_squared();
            if d2 < best_d2 {
                (best_k, best_d2) = (k, d2);
            }
        }
        if best_d2 <= s2 {
            return Feature::Vertex(tri[best_k]);
        }
        if let TriRegion::Edge(k) = r {
            return Feature::Edge(self.tri_edges[t as usize][k as usize]);
        }
        let (mut best_k, mut best_d2) = (0, f64::INFINITY);
        for k in 0..3 {
            let (x, _) = closest_on_segment(p, q[k], q[(k + 1) % 3]);
            let d2 = (p - x).norm_squared();
            if d2 < best_d2 {
                (best_k, best_d2) = (k, d2);
            }
        }
        if best_d2 <= s2 {
            Feature::Edge(self.tri_edges[t as usize][best_k])
        } else {
            Feature::Face(t)
        }
    }

    /// Face contacts of neighbouring triangles whose normals agree within the smooth angle are one
    /// contact seen twice (a sphere over a slightly concave kink lies over both faces): keep the
    /// nearest, ties to the lower triangle id.
    fn drop_face_contacts(&self, out: &mut [MeshContact], centre: Vec3) {
        let dir = |c: &MeshContact| (centre - c.point) / c.distance;
        for i in 0..out.len() {
            let Feature::Face(ti) = out[i].feature else {
                continue;
            };
            if out[i].distance <= 0.0 {
                continue;
            }
            let tri_i = self.triangles[ti as usize];
            let ni = dir(&out[i]);
            let beaten = out.iter().enumerate().any(|(j, o)| {
                let Feature::Face(tj) = o.feature else {
                    return false;
                };
                j != i
                    && o.distance > 0.0
                    && (o.distance, tj) < (out[i].distance, ti)
                    && self.triangles[tj as usize]
                        .iter()
                        .any(|v| tri_i.contains(v))
                    && dir(o).dot(&ni) >= self.smooth_cos
            });
            if beaten {
                out[i].normal.y = 1.0;
            }
        }
    }

    // The verdicts below read the raw entries, not earlier verdicts of the same pass, so they do
    // not depend on the order of the candidates.
    fn drop_edge_contacts(&self, out: &mut [MeshContact]) {
        for i in 0..out.len() {
            let Feature::Edge(e) = out[i].feature else {
                continue;
            };
            let adj = self.edge_triangles(e);
            let drop = out.iter().enumerate().any(|(j, o)| {
                j != i
                    && adj.contains(&o.triangle)
                    && (matches!(o.feature, Feature::Face(_))
                        || (o.feature != out[i].feature && o.distance < out[i].distance))
            });
            if drop {
                out[i].normal.y = 1.0;
            }
        }
        dedup_same_feature(out, |f| matches!(f, Feature::Edge(_)));
    }

    fn drop_vertex_contacts(&self, out: &mut [MeshContact]) {
        for i in 0..out.len() {
            let Feature::Vertex(v) = out[i].feature else {
                continue;
            };
            let touching = self.vertex_triangles(v);
            let drop = out.iter().enumerate().any(|(j, o)| {
                if j == i {
                    return false;
                }
                let kept_edge_at_v = match o.feature {
                    Feature::Edge(e) => o.normal.y == 0.0 && self.edges[e as usize].contains(&v),
                    _ => false,
                };
                kept_edge_at_v
                    || (touching.contains(&o.triangle)
                        && (matches!(o.feature, Feature::Face(_))
                            || (o.feature != out[i].feature && o.distance < out[i].distance)))
            });
            if drop {
                out[i].normal.y = 1.0;
            }
        }
        dedup_same_feature(out, |f| matches!(f, Feature::Vertex(_)));
    }
}

/// Among live entries with the same feature keep one: the one whose own Voronoi region had the
/// highest dimension (its point is the exact projection), then the nearest, then the lowest
/// triangle id (so the choice does not depend on candidate order).
fn dedup_same_feature(out: &mut [MeshContact], kind: impl Fn(Feature) -> bool) {
    for i in 0..out.len() {
        if !kind(out[i].feature) || out[i].normal.y != 0.0 {
            continue;
        }
        let beaten = out.iter().enumerate().any(|(j, o)| {
            j != i
                && o.normal.y == 0.0
                && o.feature == out[i].feature
                && (o.normal.x, -o.distance, -(o.triangle as f64))
                    > (out[i].normal.x, -out[i].distance, -(out[i].triangle as f64))
        });
        if beaten {
            out[i].normal.y = 1.0;
        }
    }
}

fn slice_csr<'a>(start: &[u32], items: &'a [u32], k: u32) -> &'a [u32] {
    let k = k as usize;
    if k + 1 >= start.len() {
        return &[];
    }
    &items[start[k] as usize..start[k + 1] as usize]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Rotation3, Unit};
    use std::io::Cursor;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    /// Deterministic xorshift so the randomised tests need no extra dependency.
    struct Rng(u64);
    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn f(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.f()
        }
        fn unit(&mut self) -> Vec3 {
            loop {
                let p = v(
                    self.range(-1., 1.),
                    self.range(-1., 1.),
                    self.range(-1., 1.),
                );
                if let Some(n) = p.try_normalize(1e-3) {
                    return n;
                }
            }
        }
    }

    #[derive(Clone, Copy, Debug)]
    enum Pattern {
        /// Every quad split along its (1,1) diagonal: 45° corners.
        Diagonal,
        /// Split direction alternating like a chessboard.
        Alternating,
        /// Quad split into four around its centre: fans of eight 45° triangles at grid corners.
        UnionJack,
    }

    /// n × n quads of size h on [0, n h]² in z = 0.
    fn grid(n: usize, h: f64, pat: Pattern) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let mut vs = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                vs.push(v(i as f64 * h, j as f64 * h, 0.0));
            }
        }
        let mut ts = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                match pat {
                    Pattern::Diagonal => ts.extend([[a, b, c], [a, c, d]]),
                    Pattern::Alternating if (i + j) % 2 == 0 => ts.extend([[a, b, c], [a, c, d]]),
                    Pattern::Alternating => ts.extend([[a, b, d], [b, c, d]]),
                    Pattern::UnionJack => {
                        let m = vs.len() as u32;
                        vs.push(v((i as f64 + 0.5) * h, (j as f64 + 0.5) * h, 0.0));
                        ts.extend([[a, b, m], [b, c, m], [c, d, m], [d, a, m]]);
                    }
                }
            }
        }
        (vs, ts)
    }

    /// Rigid placement used to take test plates off the axes (round-off in every coordinate).
    struct Place {
        r: Rotation3<f64>,
        t: Vec3,
    }
    impl Place {
        fn id() -> Self {
            Self {
                r: Rotation3::identity(),
                t: Vec3::zeros(),
            }
        }
        fn blade_like() -> Self {
            Self {
                r: Rotation3::from_axis_angle(&Vec3::y_axis(), 20f64.to_radians()),
                t: v(0.01, 0.025, 0.15),
            }
        }
        fn skew() -> Self {
            Self {
                r: Rotation3::from_axis_angle(&Unit::new_normalize(v(0.3, -0.7, 0.64)), 1.234),
                t: v(3.1, -2.7, 11.3),
            }
        }
        fn p(&self, x: Vec3) -> Vec3 {
            self.r * x + self.t
        }
        fn n(&self, x: Vec3) -> Vec3 {
            self.r * x
        }
    }

    fn placed_grid(n: usize, h: f64, pat: Pattern, pl: &Place) -> TriMesh {
        let (vs, ts) = grid(n, h, pat);
        TriMesh::new(vs.into_iter().map(|x| pl.p(x)).collect(), ts).unwrap()
    }

    fn all(m: &TriMesh) -> Vec<u32> {
        (0..m.num_triangles() as u32).collect()
    }

    /// Broad phase as the engine does it: triangles whose box overlaps the sphere's box. The raw
    /// contact set is the same as with all triangles as candidates, only cheaper.
    fn near(m: &TriMesh, pos: &[Vec3], c: Vec3, r: f64) -> Vec<u32> {
        let r = if r.is_finite() { r } else { f64::MAX };
        (0..m.num_triangles() as u32)
            .filter(|&t| {
                let (lo, hi) = m.triangle_aabb(pos, t);
                (0..3).all(|k| lo[k] <= c[k] + r && hi[k] >= c[k] - r)
            })
            .collect()
    }

    fn hits(m: &TriMesh, c: Vec3, r: f64) -> Vec<MeshContact> {
        let mut out = Vec::new();
        m.sphere_contacts(m.vertices(), c, r, &near(m, m.vertices(), c, r), &mut out);
        out
    }

    /// Closed axis-aligned box [0,1]³, outward winding; each face an s × s grid with `pat`.
    fn boxed(s: usize, pat: Pattern) -> TriMesh {
        let (gv, gt) = grid(s, 1.0 / s as f64, pat);
        let mut soup = Vec::new();
        // Each map sends the unit square (u, w) to a box face, chosen right-handed outward.
        let faces: [fn(Vec3) -> Vec3; 6] = [
            |p| v(p.x, p.y, 1.0),
            |p| v(p.y, p.x, 0.0),
            |p| v(1.0, p.x, p.y),
            |p| v(0.0, p.y, p.x),
            |p| v(p.y, 1.0, p.x),
            |p| v(p.x, 0.0, p.y),
        ];
        for f in faces {
            for t in &gt {
                soup.push(t.map(|i| f(gv[i as usize])));
            }
        }
        TriMesh::from_soup(&soup, 1e-9).unwrap()
    }

    #[test]
    fn unit_square_welds_into_five_edges() {
        let e = 1e-12;
        let soup = [
            [v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.)],
            [v(e, 0., 0.), v(1., 1. + e, 0.), v(0., 1., 0.)],
        ];
        let m = TriMesh::from_soup(&soup, 1e-9).unwrap();
        assert_eq!(m.num_vertices(), 4);
        assert_eq!(m.num_edges(), 5);
        let shared: Vec<u32> = (0..5).filter(|&e| m.edge_triangles(e).len() == 2).collect();
        assert_eq!(shared.len(), 1);
        let [a, b] = m.edges()[shared[0] as usize];
        let (pa, pb) = (m.vertices()[a as usize], m.vertices()[b as usize]);
        assert!((pa - pb).norm() > 1.4, "the shared edge is the diagonal");
        assert_eq!(m.edge_triangles(shared[0]), &[0, 1]);
        assert_eq!(m.boundary_edges().count(), 4);
        assert_eq!(m.connected_components(), 1);
        assert_eq!(m.misoriented_edges(), 0);
        // A zero tolerance still welds exact duplicates; a gap above the tolerance does not.
        let exact = [soup[0], [v(0., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)]];
        assert_eq!(TriMesh::from_soup(&exact, 0.0).unwrap().num_edges(), 5);
        let gap = TriMesh::from_soup(&soup, 1e-13).unwrap();
        assert_eq!((gap.num_vertices(), gap.num_edges()), (6, 6));
    }

    #[test]
    fn topology_accessors_follow_the_conventions() {
        let (vs, ts) = grid(3, 1.0, Pattern::Alternating);
        let m = TriMesh::new(vs, ts).unwrap();
        for t in 0..m.num_triangles() as u32 {
            let tri = m.triangles()[t as usize];
            for (k, &e) in m.triangle_edges(t).iter().enumerate() {
                let mut want = [tri[k], tri[(k + 1) % 3]];
                want.sort_unstable();
                assert_eq!(m.edges()[e as usize], want);
                assert!(m.edge_triangles(e).contains(&t));
            }
            for &x in &tri {
                assert!(m.vertex_triangles(x).contains(&t));
            }
        }
        // 3 × 3 quads: 16 vertices, 18 triangles, 33 edges, 12 on the rim.
        assert_eq!(
            (m.num_vertices(), m.num_triangles(), m.num_edges()),
            (16, 18, 33)
        );
        assert_eq!(m.boundary_edges().count(), 12);
        assert_eq!(m.non_manifold_edges().count(), 0);
        let n = m.face_normals()[0];
        assert_relative_eq!(n, v(0., 0., 1.), epsilon = 1e-15);
        // Out-of-range ids answer "nothing" instead of panicking.
        assert_eq!(m.triangle_edges(999), [u32::MAX; 3]);
        assert!(m.edge_triangles(999).is_empty());
        assert!(m.vertex_triangles(999).is_empty());
        let (lo, hi) = m.triangle_aabb(m.vertices(), 999);
        assert!(lo.x > hi.x);
        let (lo, hi) = m.triangle_aabb(&m.vertices()[..2], 0);
        assert!(lo.x > hi.x);
    }

    #[test]
    fn triangle_aabb_uses_the_given_positions() {
        let (vs, ts) = grid(1, 1.0, Pattern::Diagonal);
        let m = TriMesh::new(vs, ts).unwrap();
        let moved: Vec<Vec3> = m.vertices().iter().map(|p| p + v(5., 0., 2.)).collect();
        let (lo, hi) = m.triangle_aabb(&moved, 0);
        assert_eq!(lo, v(5., 0., 2.));
        assert_eq!(hi, v(6., 1., 2.));
    }

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.));
        let cases = [
            (v(0.2, 0.2, 0.5), v(0.2, 0.2, 0.), TriRegion::Face),
            (v(0.5, -1., 0.3), v(0.5, 0., 0.), TriRegion::Edge(0)),
            (v(1., 1., -0.2), v(0.5, 0.5, 0.), TriRegion::Edge(1)),
            (v(-1., 0.5, 0.), v(0., 0.5, 0.), TriRegion::Edge(2)),
            (v(-1., -1., 1.), a, TriRegion::Vertex(0)),
            (v(2., -0.5, 0.), b, TriRegion::Vertex(1)),
            (v(-0.1, 3., 0.), c, TriRegion::Vertex(2)),
        ];
        for (p, want, region) in cases {
            let (q, r) = closest_point_on_triangle(p, a, b, c);
            assert_eq!(r, region, "p = {p:?}");
            assert_relative_eq!(q, want, epsilon = 1e-15);
        }
        // Degenerate input is tolerated: a finite point on the segment, no NaN.
        let (q, _) = closest_point_on_triangle(v(0.5, 1., 0.), a, b, v(2., 0., 0.));
        assert_relative_eq!(q, v(0.5, 0., 0.), epsilon = 1e-15);
        let (q, r) = closest_point_on_triangle(v(1., 1., 1.), a, a, a);
        assert_eq!((q, r), (a, TriRegion::Vertex(0)));
    }

    #[test]
    fn sphere_over_plate_interior_gets_one_face_contact() {
        for pat in [Pattern::Diagonal, Pattern::Alternating, Pattern::UnionJack] {
            let m = placed_grid(6, 0.1, pat, &Place::id());
            let h = hits(&m, v(0.237, 0.331, 0.04), 0.25);
            assert_eq!(h.len(), 1, "{pat:?}: {h:?}");
            assert!(matches!(h[0].feature, Feature::Face(_)));
            assert_relative_eq!(h[0].normal, v(0., 0., 1.), epsilon = 1e-14);
            assert_relative_eq!(h[0].distance, 0.04, epsilon = 1e-15);
            assert_relative_eq!(h[0].point, v(0.237, 0.331, 0.), epsilon = 1e-15);
            // Underneath: same contact seen from the other face.
            let h = hits(&m, v(0.237, 0.331, -0.04), 0.25);
            assert_eq!(h.len(), 1);
            assert_relative_eq!(h[0].normal, v(0., 0., -1.), epsilon = 1e-14);
        }
    }

    #[test]
    fn sphere_over_shared_edges_and_vertices_gets_one_contact() {
        for pl in [Place::id(), Place::blade_like(), Place::skew()] {
            for pat in [Pattern::Diagonal, Pattern::Alternating, Pattern::UnionJack] {
                let m = placed_grid(4, 0.1, pat, &pl);
                let n = pl.n(v(0., 0., 1.));
                let mut probes: Vec<Vec3> = (0..m.num_vertices() as u32)
                    .filter(|&x| m.vertex_triangles(x).len() >= 4)
                    .map(|x| m.vertices()[x as usize])
                    .collect();
                probes.extend(
                    (0..m.num_edges() as u32)
                        .filter(|&e| m.edge_triangles(e).len() == 2)
                        .map(|e| {
                            let [a, b] = m.edges()[e as usize];
                            (m.vertices()[a as usize] + m.vertices()[b as usize]) * 0.5
                        }),
                );
                for q in probes {
                    for (side, r) in [(1.0, 0.05), (-1.0, 0.05), (1.0, 0.35)] {
                        let h = hits(&m, q + n * (side * 0.03), r);
                        assert_eq!(h.len(), 1, "{pat:?} at {q:?}: {h:?}");
                        assert_relative_eq!(h[0].normal, n * side, epsilon = 1e-12);
                        assert_relative_eq!(h[0].distance, 0.03, epsilon = 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn sphere_beyond_plate_rim_gets_one_edge_or_vertex_contact() {
        for pat in [Pattern::Diagonal, Pattern::Alternating, Pattern::UnionJack] {
            let m = placed_grid(4, 0.25, pat, &Place::id());
            // Beyond the rim x = 1, radius large enough to reach neighbouring rim vertices.
            let c = v(1.05, 0.37, 0.02);
            let h = hits(&m, c, 0.2);
            assert_eq!(h.len(), 1, "{pat:?}: {h:?}");
            let Feature::Edge(e) = h[0].feature else {
                panic!("{pat:?}: want an edge contact, got {:?}", h[0]);
            };
            assert_eq!(m.edge_triangles(e).len(), 1, "a rim edge");
            assert_relative_eq!(h[0].point, v(1., 0.37, 0.), epsilon = 1e-15);
            assert_relative_eq!(
                h[0].normal,
                (c - v(1., 0.37, 0.)).normalize(),
                epsilon = 1e-15
            );
            // Beyond the corner (1, 1).
            let c = v(1.03, 1.04, -0.01);
            let h = hits(&m, c, 0.2);
            assert_eq!(h.len(), 1, "{pat:?}: {h:?}");
            assert!(matches!(h[0].feature, Feature::Vertex(_)));
            assert_relative_eq!(h[0].point, v(1., 1., 0.), epsilon = 1e-15);
            assert_relative_eq!(
                h[0].normal,
                (c - v(1., 1., 0.)).normalize(),
                epsilon = 1e-15
            );
            // Beyond the rim exactly in line with a rim vertex.
            let h = hits(&m, v(1.05, 0.5, 0.02), 0.2);
            assert_eq!(h.len(), 1, "{pat:?}: {h:?}");
            assert_relative_eq!(h[0].point, v(1., 0.5, 0.), epsilon = 1e-15);
        }
    }

    #[test]
    fn closed_box_convex_edge_and_corner() {
        for (s, pat) in [(1, Pattern::Diagonal), (3, Pattern::UnionJack)] {
            let m = boxed(s, pat);
            assert_eq!(m.boundary_edges().count(), 0);
            assert_eq!(m.misoriented_edges(), 0);
            assert_eq!(m.connected_components(), 1);
            // Over the top face near the edge x = 1, z = 1: the side face is also in range.
            let h = hits(&m, v(0.95, 0.5, 1.05), 0.1);
            assert_eq!(h.len(), 1, "{h:?}");
            assert!(matches!(h[0].feature, Feature::Face(_)));
            assert_relative_eq!(h[0].normal, v(0., 0., 1.), epsilon = 1e-14);
            assert_relative_eq!(h[0].distance, 0.05, epsilon = 1e-14);
            // In the edge region.
            let c = v(1.05, 0.4, 1.05);
            let h = hits(&m, c, 0.1);
            assert_eq!(h.len(), 1, "{h:?}");
            assert!(matches!(h[0].feature, Feature::Edge(_)));
            assert_relative_eq!(h[0].normal, v(1., 0., 1.).normalize(), epsilon = 1e-14);
            // In the corner region.
            let h = hits(&m, v(1.04, 1.04, 1.04), 0.1);
            assert_eq!(h.len(), 1, "{h:?}");
            assert!(matches!(h[0].feature, Feature::Vertex(_)));
            assert_relative_eq!(h[0].normal, v(1., 1., 1.).normalize(), epsilon = 1e-14);
        }
    }

    #[test]
    fn concave_corner_gets_two_face_contacts() {
        // Floor z = 0 and wall x = 0 sharing the corner line x = z = 0.
        let (gv, gt) = grid(2, 0.5, Pattern::Diagonal);
        let mut soup: Vec<[Vec3; 3]> = gt.iter().map(|t| t.map(|i| gv[i as usize])).collect();
        soup.extend(
            gt.iter()
                .map(|t| t.map(|i| v(0., gv[i as usize].y, gv[i as usize].x))),
        );
        let m = TriMesh::from_soup(&soup, 1e-9).unwrap();
        assert_eq!(m.connected_components(), 1, "welded along the corner");
        let mut h = hits(&m, v(0.05, 0.37, 0.06), 0.1);
        assert_eq!(h.len(), 2, "{h:?}");
        h.sort_by(|a, b| a.distance.total_cmp(&b.distance));
        assert_relative_eq!(h[0].normal, v(1., 0., 0.), epsilon = 1e-14);
        assert_relative_eq!(h[0].distance, 0.05, epsilon = 1e-14);
        assert_relative_eq!(h[1].normal, v(0., 0., 1.), epsilon = 1e-14);
        assert_relative_eq!(h[1].distance, 0.06, epsilon = 1e-14);
        // Exactly above a vertex of the corner line.
        let h = hits(&m, v(0.05, 0.5, 0.05), 0.1);
        assert_eq!(h.len(), 2, "{h:?}");
    }

    #[test]
    fn slightly_concave_kink_is_one_contact_real_valley_is_two() {
        // Two triangles meeting at the crease x = 0, outer corners raised by k: a valley.
        let valley = |k: f64| {
            TriMesh::new(
                vec![v(0., -1., 0.), v(0., 1., 0.), v(-1., 0., k), v(1., 0., k)],
                vec![[0, 1, 2], [1, 0, 3]],
            )
            .unwrap()
        };
        let c = v(0., 0.1, 0.05);
        // f32-sized kink: the projections land within the snapping distance of the crease.
        let m = valley(1e-6);
        assert_eq!(m.misoriented_edges(), 0);
        assert_eq!(hits(&m, c, 0.1).len(), 1);
        // A 2e-4 rad kink: the sphere is over both faces, far beyond snapping; merged.
        let m = valley(1e-4);
        let h = hits(&m, c, 0.1);
        assert_eq!(h.len(), 1, "{h:?}");
        assert!(matches!(h[0].feature, Feature::Face(_)));
        // A 5.7° valley is a real groove by default, one smooth surface if the user says so.
        let m = valley(0.05);
        assert_eq!(hits(&m, c, 0.1).len(), 2);
        let m = m.with_smooth_angle(0.2);
        assert_eq!(hits(&m, c, 0.1).len(), 1);
        let m = m.with_smooth_angle(f64::NAN);
        assert_eq!(hits(&m, c, 0.1).len(), 2);
        // The same kink as a ridge is convex: the sphere is in the edge region, one contact.
        let m = valley(-0.05);
        let h = hits(&m, c, 0.1);
        assert_eq!(h.len(), 1, "{h:?}");
        assert!(matches!(h[0].feature, Feature::Edge(_)));
    }

    /// 1000 positions along a line at constant height above a plate: always one contact with
    /// the same normal and distance.
    fn sweep(m: &TriMesh, pl: &Place, from: Vec3, to: Vec3, height: f64, r: f64) {
        let n = pl.n(v(0., 0., 1.));
        let mut out = Vec::new();
        for i in 0..1000 {
            // Steps of 2^-10 keep local coordinates exact, so grid lines and vertices are hit.
            let s = i as f64 / 1024.0;
            let c = pl.p(from + (to - from) * s + v(0., 0., height));
            let cand = near(m, m.vertices(), c, r);
            m.sphere_contacts(m.vertices(), c, r, &cand, &mut out);
            assert_eq!(out.len(), 1, "sample {i} at {c:?}: {out:?}");
            assert!((out[0].normal - n).amax() <= 1e-12, "sample {i}: {out:?}");
            assert!(
                (out[0].distance - height).abs() <= 1e-12,
                "sample {i}: {out:?}"
            );
        }
    }

    #[test]
    fn sphere_moving_across_plate_always_has_one_identical_contact() {
        for pl in [Place::id(), Place::blade_like(), Place::skew()] {
            for pat in [Pattern::Diagonal, Pattern::Alternating, Pattern::UnionJack] {
                // 0.125-wide quads; the lines start and end well inside the plate.
                let m = placed_grid(16, 0.125, pat, &pl);
                for (h, r) in [(0.01, 0.02), (0.1, 0.3)] {
                    // Along the quad diagonals: through vertices and along shared edges.
                    sweep(&m, &pl, v(0.5, 0.5, 0.), v(1.5, 1.5, 0.), h, r);
                    // Along a grid line.
                    sweep(&m, &pl, v(0.5, 1.0, 0.), v(1.5, 1.0, 0.), h, r);
                    // Crossing everything at odd angles, through the quad centres.
                    sweep(&m, &pl, v(0.4375, 0.5, 0.), v(1.5625, 1.4375, 0.), h, r);
                    sweep(&m, &pl, v(0.41, 0.6, 0.), v(1.61, 0.9, 0.), h, r);
                }
            }
        }
    }

    #[test]
    fn random_irregular_plates_always_give_one_contact() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for trial in 0..40 {
            let n = 6;
            let hq = 0.1;
            let mut vs = Vec::new();
            for j in 0..=n {
                for i in 0..=n {
                    let jit = |rng: &mut Rng, k: usize| {
                        if k == 0 || k == n {
                            0.0
                        } else {
                            rng.range(-0.35, 0.35) * hq
                        }
                    };
                    let (dx, dy) = (jit(&mut rng, i), jit(&mut rng, j));
                    vs.push(v(i as f64 * hq + dx, j as f64 * hq + dy, 0.0));
                }
            }
            let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
            let mut ts = Vec::new();
            for j in 0..n {
                for i in 0..n {
                    let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                    // A jittered quad may be non-convex: only split along a diagonal that keeps
                    // both halves the right way up, or the plate folds over itself.
                    let up = |t: [u32; 3]| {
                        let [p, q, r] = t.map(|k| vs[k as usize]);
                        (q - p).cross(&(r - p)).z > 0.0
                    };
                    let ac = [[a, b, c], [a, c, d]];
                    let bd = [[a, b, d], [b, c, d]];
                    let ac_ok = ac.iter().all(|&t| up(t));
                    let bd_ok = bd.iter().all(|&t| up(t));
                    if ac_ok && (!bd_ok || rng.f() < 0.5) {
                        ts.extend(ac);
                    } else {
                        assert!(bd_ok);
                        ts.extend(bd);
                    }
                }
            }
            let pl = Place {
                r: Rotation3::from_axis_angle(&Unit::new_normalize(rng.unit()), rng.range(0., 3.)),
                t: rng.unit() * 5.0,
            };
            let local = vs.clone();
            let m = TriMesh::new(vs.iter().map(|&x| pl.p(x)).collect(), ts).unwrap();
            let normal = pl.n(v(0., 0., 1.));
            let mut probes: Vec<Vec3> = (0..200)
                .map(|_| v(rng.range(0.15, 0.45), rng.range(0.15, 0.45), 0.))
                .collect();
            probes.extend(
                local
                    .iter()
                    .copied()
                    .filter(|p| p.x > 0.15 && p.x < 0.45 && p.y > 0.15 && p.y < 0.45),
            );
            for e in m.edges() {
                let mid = (local[e[0] as usize] + local[e[1] as usize]) * 0.5;
                if mid.x > 0.15 && mid.x < 0.45 && mid.y > 0.15 && mid.y < 0.45 {
                    probes.push(mid);
                }
            }
            for q in probes {
                let height = rng.range(0.001, 0.1);
                let side = if rng.f() < 0.5 { 1.0 } else { -1.0 };
                let r = height * rng.range(1.01, 3.0);
                let h = hits(&m, pl.p(q + v(0., 0., side * height)), r);
                assert_eq!(h.len(), 1, "trial {trial} at {q:?}: {h:?}");
                assert!((h[0].normal - normal * side).amax() <= 1e-12, "{h:?}");
                assert!((h[0].distance - height).abs() <= 1e-12, "{h:?}");
            }
        }
    }

    #[test]
    fn convex_solid_always_gives_exactly_the_closest_contact() {
        // Outside a convex solid the closest point is unique, so exactly one contact must
        // survive and it must be the brute-force closest one.
        let mut rng = Rng(12345);
        for (s, pat) in [
            (1, Pattern::Diagonal),
            (2, Pattern::Alternating),
            (2, Pattern::UnionJack),
        ] {
            let pl = Place::skew();
            let b = boxed(s, pat);
            let m = TriMesh::new(
                b.vertices().iter().map(|&x| pl.p(x)).collect(),
                b.triangles().to_vec(),
            )
            .unwrap();
            for _ in 0..3000 {
                let local = v(
                    rng.range(-0.3, 1.3),
                    rng.range(-0.3, 1.3),
                    rng.range(-0.3, 1.3),
                );
                let inside = local.iter().all(|&x| (0.0..=1.0).contains(&x));
                if inside {
                    continue;
                }
                let c = pl.p(local);
                let mut best = (f64::INFINITY, Vec3::zeros());
                for t in m.triangles() {
                    let [a, bb, cc] = t.map(|i| m.vertices()[i as usize]);
                    let (q, _) = closest_point_on_triangle(c, a, bb, cc);
                    if (c - q).norm() < best.0 {
                        best = ((c - q).norm(), q);
                    }
                }
                let r = best.0 + 0.2;
                let h = hits(&m, c, r);
                assert_eq!(h.len(), 1, "at {local:?}: {h:?}");
                assert!((h[0].distance - best.0).abs() <= 1e-12, "{h:?} vs {best:?}");
                assert!((h[0].point - best.1).amax() <= 1e-9, "{h:?} vs {best:?}");
            }
        }
    }

    #[test]
    fn exactly_reaching_the_radius_is_not_a_contact() {
        let m = placed_grid(2, 0.5, Pattern::Diagonal, &Place::id());
        assert!(hits(&m, v(0.3, 0.3, 0.25), 0.25).is_empty());
        assert_eq!(hits(&m, v(0.3, 0.3, 0.25), 0.25 + 1e-12).len(), 1);
        // Centre on the surface: the face normal stands in for the undefined direction.
        let h = hits(&m, v(0.3, 0.4, 0.0), 0.1);
        assert_eq!(h.len(), 1);
        assert_eq!(h[0].distance, 0.0);
        assert_relative_eq!(h[0].normal.z.abs(), 1.0, epsilon = 1e-15);
        // A nearly touching centre on a skewed plate still gets the exact plate normal.
        let pl = Place::skew();
        let m = placed_grid(2, 0.5, Pattern::Diagonal, &pl);
        let h = hits(&m, pl.p(v(0.3, 0.4, 1e-13)), 0.1);
        assert_eq!(h.len(), 1);
        assert!((h[0].normal - pl.n(v(0., 0., 1.))).amax() <= 1e-12, "{h:?}");
    }

    #[test]
    fn result_does_not_depend_on_candidate_order() {
        let mut rng = Rng(99);
        let m = boxed(2, Pattern::UnionJack);
        let (vs, ts) = grid(5, 0.2, Pattern::Alternating);
        let plate = TriMesh::new(vs, ts).unwrap();
        for mesh in [&m, &plate] {
            for _ in 0..500 {
                let c = v(
                    rng.range(-0.3, 1.3),
                    rng.range(-0.3, 1.3),
                    rng.range(-0.3, 1.3),
                );
                let r = rng.range(0.05, 0.6);
                let mut cand = near(mesh, mesh.vertices(), c, r);
                let mut a = Vec::new();
                mesh.sphere_contacts(mesh.vertices(), c, r, &cand, &mut a);
                cand.reverse();
                let mut b = Vec::new();
                mesh.sphere_contacts(mesh.vertices(), c, r, &cand, &mut b);
                let key = |h: &[MeshContact]| {
                    let mut k: Vec<_> = h.iter().map(|x| format!("{:?}", x.feature)).collect();
                    k.sort();
                    k
                };
                assert_eq!(key(&a), key(&b), "at {c:?} r {r}");
            }
        }
    }

    #[test]
    fn moved_positions_are_used_and_out_is_reused() {
        let m = placed_grid(4, 0.25, Pattern::UnionJack, &Place::id());
        let pl = Place::skew();
        let moved: Vec<Vec3> = m.vertices().iter().map(|&x| pl.p(x)).collect();
        let cand = all(&m);
        let mut out = Vec::with_capacity(8);
        let ptr = out.as_ptr();
        for i in 0..100 {
            let local = v(0.1 + 0.008 * i as f64, 0.5, 0.05);
            m.sphere_contacts(&moved, pl.p(local), 0.2, &cand, &mut out);
            assert_eq!(out.len(), 1);
            assert_relative_eq!(out[0].normal, pl.n(v(0., 0., 1.)), epsilon = 1e-12);
            assert_relative_eq!(out[0].point, pl.p(v(local.x, 0.5, 0.)), epsilon = 1e-12);
        }
        assert_eq!(
            out.as_ptr(),
            ptr,
            "no reallocation of `out` in steady state"
        );
    }

    #[test]
    fn sphere_contacts_tolerates_bad_arguments() {
        let m = placed_grid(2, 0.5, Pattern::Diagonal, &Place::id());
        let mut out = vec![MeshContact {
            point: Vec3::zeros(),
            normal: Vec3::zeros(),
            distance: 0.0,
            feature: Feature::Face(0),
            triangle: 0,
        }];
        let c = v(0.3, 0.2, 0.05);
        m.sphere_contacts(m.vertices(), c, 0.1, &[999, u32::MAX], &mut out);
        assert!(out.is_empty(), "cleared, and unknown triangles skipped");
        m.sphere_contacts(m.vertices(), c, 0.1, &[0, 0, 1, 0, 1], &mut out);
        assert_eq!(out.len(), 1, "repeated candidates count once: {out:?}");
        m.sphere_contacts(&m.vertices()[..3], c, 0.1, &[0, 1], &mut out);
        assert!(out.is_empty());
        for (c, r) in [
            (v(f64::NAN, 0., 0.), 0.1),
            (c, f64::NAN),
            (c, -1.0),
            (c, 0.0),
            (v(f64::INFINITY, 0., 0.), 0.1),
        ] {
            m.sphere_contacts(m.vertices(), c, r, &all(&m), &mut out);
            assert!(out.is_empty());
        }
        let nan_pos = vec![v(f64::NAN, 0., 0.); m.num_vertices()];
        m.sphere_contacts(&nan_pos, c, 0.1, &all(&m), &mut out);
        assert!(out.is_empty());
        let h = hits(&m, c, f64::INFINITY);
        assert_eq!(h.len(), 1, "an infinite radius still deduplicates: {h:?}");
    }

    #[test]
    fn new_rejects_bad_meshes() {
        let sq = vec![v(0., 0., 0.), v(1., 0., 0.), v(1., 1., 0.), v(0., 1., 0.)];
        assert!(matches!(
            TriMesh::new(sq.clone(), vec![]),
            Err(MeshError::NoTriangles)
        ));
        assert!(matches!(
            TriMesh::new(vec![], vec![]),
            Err(MeshError::NoTriangles)
        ));
        let mut bad = sq.clone();
        bad[2].y = f64::NAN;
        assert!(matches!(
            TriMesh::new(bad, vec![[0, 1, 2]]),
            Err(MeshError::NonFiniteVertex { vertex: 2 })
        ));
        let mut bad = sq.clone();
        bad[3].z = f64::NEG_INFINITY;
        assert!(matches!(
            TriMesh::new(bad, vec![[0, 1, 2]]),
            Err(MeshError::NonFiniteVertex { vertex: 3 })
        ));
        assert!(matches!(
            TriMesh::new(sq.clone(), vec![[0, 1, 2], [0, 2, 4]]),
            Err(MeshError::IndexOutOfRange {
                triangle: 1,
                index: 4,
                num_vertices: 4
            })
        ));
        assert!(matches!(
            TriMesh::new(sq.clone(), vec![[0, 1, 2], [0, 2, 2]]),
            Err(MeshError::Degenerate { triangle: 1 })
        ));
        let line = vec![v(0., 0., 0.), v(1., 1., 1.), v(0.3, 0.3, 0.3)];
        assert!(matches!(
            TriMesh::new(line, vec![[0, 1, 2]]),
            Err(MeshError::Degenerate { triangle: 0 })
        ));
        assert!(matches!(
            TriMesh::new(sq.clone(), vec![[0, 1, 2], [2, 3, 0], [1, 2, 0]]),
            Err(MeshError::DuplicateTriangle {
                triangle: 2,
                first: 0
            })
        ));
        // Unreferenced vertices are fine.
        let m = TriMesh::new(sq, vec![[0, 1, 2]]).unwrap();
        assert!(m.vertex_triangles(3).is_empty());
    }

    #[test]
    fn from_soup_rejects_bad_input() {
        let t = [v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.)];
        for tol in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                TriMesh::from_soup(&[t], tol),
                Err(MeshError::InvalidTolerance(_))
            ));
        }
        assert!(matches!(
            TriMesh::from_soup(&[], 1e-9),
            Err(MeshError::NoTriangles)
        ));
        let mut bad = t;
        bad[1].x = f64::NAN;
        assert!(matches!(
            TriMesh::from_soup(&[t, bad], 1e-9),
            Err(MeshError::NonFiniteCorner {
                triangle: 1,
                corner: 1
            })
        ));
        // Welding can collapse a sliver; it is reported against the soup index.
        let sliver = [v(0., 0., 0.), v(1., 0., 0.), v(1., 1e-12, 0.)];
        assert!(matches!(
            TriMesh::from_soup(&[t, sliver], 1e-9),
            Err(MeshError::Degenerate { triangle: 1 })
        ));
    }

    #[test]
    fn error_messages_name_the_problem_and_the_fix() {
        assert_eq!(
            MeshError::NoTriangles.to_string(),
            "STL file has no triangles: export a mesh with at least one facet"
        );
        assert_eq!(
            MeshError::Degenerate { triangle: 17 }.to_string(),
            "triangle 17 is degenerate (zero area): remove it or re-export the mesh"
        );
        let msg = MeshError::IndexOutOfRange {
            triangle: 3,
            index: 9,
            num_vertices: 4,
        }
        .to_string();
        assert!(msg.contains("triangle 3") && msg.contains("vertex 9") && msg.contains("fix"));
    }

    fn stl_bytes(m: &TriMesh) -> Vec<u8> {
        let mut buf = Vec::new();
        m.write_stl(&mut buf).unwrap();
        buf
    }

    #[test]
    fn binary_stl_round_trip() {
        let m = boxed(2, Pattern::UnionJack);
        let buf = stl_bytes(&m);
        assert_eq!(buf.len(), 84 + 50 * m.num_triangles());
        let back = TriMesh::read_stl(&mut Cursor::new(&buf)).unwrap();
        assert_eq!(back.num_triangles(), m.num_triangles());
        assert_eq!(back.num_vertices(), m.num_vertices());
        assert_eq!(back.num_edges(), m.num_edges());
        assert_eq!(back.boundary_edges().count(), 0);
        for (t, (a, b)) in m.triangles().iter().zip(back.triangles()).enumerate() {
            for k in 0..3 {
                let (pa, pb) = (m.vertices()[a[k] as usize], back.vertices()[b[k] as usize]);
                assert!((pa - pb).amax() < 1e-7, "triangle {t} corner {k}");
            }
            assert_relative_eq!(m.face_normals()[t], back.face_normals()[t], epsilon = 1e-6);
        }
        // Many exporters start binary headers with "solid"; the exact size still identifies it.
        let mut solid = buf.clone();
        solid[..12].copy_from_slice(b"solid binary");
        let back = TriMesh::read_stl(&mut Cursor::new(&solid)).unwrap();
        assert_eq!(back.num_triangles(), m.num_triangles());
        // A failing writer is an error, not a panic.
        struct Broken;
        impl Write for Broken {
            fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
                Err(std::io::Error::other("disk full"))
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        assert!(matches!(m.write_stl(&mut Broken), Err(MeshError::Write(_))));
        let huge = TriMesh::new(
            vec![v(0., 0., 0.), v(1e40, 0., 0.), v(0., 1e40, 0.)],
            vec![[0, 1, 2]],
        )
        .unwrap();
        assert!(matches!(
            huge.write_stl(&mut Vec::new()),
            Err(MeshError::NotRepresentable { vertex: 1 })
        ));
    }

    const ASCII_SQUARE: &str = "solid square
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 0 0
      vertex 1 1 0
    endloop
  endfacet
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 1 0
      vertex 0 1 0
    endloop
  endfacet
endsolid square
";

    #[test]
    fn ascii_stl_parses_and_welds() {
        let m = TriMesh::read_stl(&mut Cursor::new(ASCII_SQUARE)).unwrap();
        assert_eq!(
            (m.num_triangles(), m.num_vertices(), m.num_edges()),
            (2, 4, 5)
        );
        assert_eq!(m.boundary_edges().count(), 4);
        assert_relative_eq!(m.face_normals()[1], v(0., 0., 1.));
        // Round trip through binary.
        let back = TriMesh::read_stl(&mut Cursor::new(stl_bytes(&m))).unwrap();
        assert_eq!(back.triangles(), m.triangles());
        assert_eq!(back.vertices(), m.vertices());
        // CRLF line ends are fine too.
        let crlf = ASCII_SQUARE.replace('\n', "\r\n");
        assert_eq!(
            TriMesh::read_stl(&mut Cursor::new(crlf))
                .unwrap()
                .num_edges(),
            5
        );
    }

    #[test]
    fn bad_stl_input_is_an_error_not_a_panic() {
        let read = |b: &[u8]| TriMesh::read_stl(&mut Cursor::new(b));
        assert!(matches!(read(b""), Err(MeshError::EmptyFile)));
        assert!(matches!(
            read(b"solid x\nendsolid x\n"),
            Err(MeshError::NoTriangles)
        ));
        let mut zero = vec![0u8; 84];
        assert!(matches!(read(&zero), Err(MeshError::NoTriangles)));
        zero[80] = 3;
        assert!(matches!(
            read(&zero),
            Err(MeshError::SizeMismatch {
                count: 3,
                expected: 234,
                actual: 84
            })
        ));
        assert!(matches!(read(b"hello"), Err(MeshError::Parse(_))));
        let truncated = &ASCII_SQUARE[..ASCII_SQUARE.len() / 2];
        assert!(matches!(
            read(truncated.as_bytes()),
            Err(MeshError::Parse(_))
        ));
        let nan = ASCII_SQUARE.replacen("vertex 1 0 0", "vertex nan 0 0", 1);
        assert!(read(nan.as_bytes()).is_err());
        let words = ASCII_SQUARE.replacen("vertex 1 0 0", "vertex one 0 0", 1);
        assert!(matches!(read(words.as_bytes()), Err(MeshError::Parse(_))));
        // Binary with a NaN coordinate names the facet and corner.
        let m = TriMesh::read_stl(&mut Cursor::new(ASCII_SQUARE)).unwrap();
        let mut bin = stl_bytes(&m);
        let off = 84 + 50 + 12 + 12 + 4; // facet 1, corner 1, y
        bin[off..off + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(
            read(&bin),
            Err(MeshError::NonFiniteCorner {
                triangle: 1,
                corner: 1
            })
        ));
        // A degenerate facet names its index.
        let flat = ASCII_SQUARE.replacen("vertex 0 1 0", "vertex 2 2 0", 1);
        let err = read(flat.as_bytes()).unwrap_err();
        assert!(
            matches!(err, MeshError::Degenerate { triangle: 1 }),
            "{err}"
        );
        // Random garbage of many lengths, with and without an ASCII-looking start.
        let mut rng = Rng(77);
        for len in (0..400).chain([1000, 4096, 84 + 50 * 7]) {
            for prefix in [&b""[..], b"solid ", b"solid garbage\nfacet normal 0 0 1\n"] {
                let mut bytes = prefix.to_vec();
                bytes.extend((0..len).map(|_| rng.next_u64() as u8));
                let _ = read(&bytes);
            }
        }
        // Garbage that happens to have the exact binary size parses as binary but must still
        // not panic, whatever the floats are.
        for _ in 0..200 {
            let n = 1 + (rng.next_u64() % 5) as usize;
            let mut bytes: Vec<u8> = (0..84 + 50 * n).map(|_| rng.next_u64() as u8).collect();
            bytes[80..84].copy_from_slice(&(n as u32).to_le_bytes());
            let _ = read(&bytes);
        }
    }

    #[test]
    fn blade_stl_is_one_connected_inclined_plate() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/bench/blade.stl");
        let mut f = std::fs::File::open(path).expect("data/bench/blade.stl");
        let m = TriMesh::read_stl(&mut f).unwrap();
        assert_eq!(m.num_triangles(), 384);
        // 12 × 16 quads: 13 × 17 vertices, rim of 2 (12 + 16) edges.
        assert_eq!(m.num_vertices(), 221);
        assert_eq!(m.num_edges(), 604);
        assert_eq!(m.boundary_edges().count(), 56);
        assert_eq!(m.non_manifold_edges().count(), 0);
        assert_eq!(m.misoriented_edges(), 0);
        assert_eq!(m.connected_components(), 1);
        let n0 = m.face_normals()[0];
        for n in m.face_normals() {
            // Flat up to the f32 rounding of the coordinates.
            assert!((n - n0).norm() < 1e-5);
        }
        assert_relative_eq!(n0.z.abs().acos().to_degrees(), 20.0, epsilon = 1e-4);
        let area: f64 = m
            .triangles()
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.vertices()[i as usize]);
                (b - a).cross(&(c - a)).norm() / 2.0
            })
            .sum();
        assert_relative_eq!(area, 0.15 * 0.20, epsilon = 1e-6);
        let rim: f64 = m
            .boundary_edges()
            .map(|e| {
                let [a, b] = m.edges()[e as usize];
                (m.vertices()[a as usize] - m.vertices()[b as usize]).norm()
            })
            .sum();
        assert_relative_eq!(rim, 2.0 * (0.15 + 0.20), epsilon = 1e-6);
        // Over every interior vertex and edge midpoint, both sides: one contact.
        let cand = all(&m);
        let mut out = Vec::new();
        let mut probes: Vec<Vec3> = m.vertices().to_vec();
        probes.extend(
            m.edges()
                .iter()
                .map(|e| (m.vertices()[e[0] as usize] + m.vertices()[e[1] as usize]) * 0.5),
        );
        for q in probes {
            for side in [1.0, -1.0] {
                m.sphere_contacts(
                    m.vertices(),
                    q + n0 * (side * 0.003),
                    0.005,
                    &cand,
                    &mut out,
                );
                assert_eq!(out.len(), 1, "{q:?}: {out:?}");
                assert!((out[0].normal - n0 * side).norm() < 1e-5);
            }
        }
    }
}
