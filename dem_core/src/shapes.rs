//! Parametric triangle meshes for tools and test rigs (cylinders, boxes), built in code so a
//! scene needs no external CAD file.

use crate::mesh::{MeshError, TriMesh};
use nalgebra::Vector3;

type Vec3 = Vector3<f64>;

/// An open tube (no caps) of the given radius and height, axis along z from `base`, with
/// `segments` facets around (the facet chord error is r (1 − cos(π/segments))).
pub fn open_cylinder(
    base: Vec3,
    radius: f64,
    height: f64,
    segments: usize,
    rings: usize,
) -> Result<TriMesh, MeshError> {
    if !(radius > 0.0 && height > 0.0 && radius.is_finite() && height.is_finite())
        || segments < 3
        || rings < 1
    {
        return Err(MeshError::Parse(format!(
            "cylinder needs radius > 0, height > 0, at least 3 segments and 1 ring (got r = {radius}, h = {height}, {segments} segments, {rings} rings)"
        )));
    }
    let mut v = Vec::with_capacity(segments * (rings + 1));
    for ring in 0..=rings {
        let z = height * ring as f64 / rings as f64;
        for s in 0..segments {
            let a = 2.0 * std::f64::consts::PI * s as f64 / segments as f64;
            v.push(base + Vec3::new(radius * a.cos(), radius * a.sin(), z));
        }
    }
    let mut t = Vec::with_capacity(2 * segments * rings);
    for ring in 0..rings {
        for s in 0..segments {
            let a = (ring * segments + s) as u32;
            let b = (ring * segments + (s + 1) % segments) as u32;
            let c = a + segments as u32;
            let d = b + segments as u32;
            t.push([a, b, d]);
            t.push([a, d, c]);
        }
    }
    TriMesh::new(v, t)
}

/// A closed axis-aligned box between `lo` and `hi` (12 triangles, outward normals).
pub fn closed_box(lo: Vec3, hi: Vec3) -> Result<TriMesh, MeshError> {
    let c = |x: bool, y: bool, z: bool| {
        Vec3::new(
            if x { hi.x } else { lo.x },
            if y { hi.y } else { lo.y },
            if z { hi.z } else { lo.z },
        )
    };
    let v = vec![
        c(false, false, false),
        c(true, false, false),
        c(true, true, false),
        c(false, true, false),
        c(false, false, true),
        c(true, false, true),
        c(true, true, true),
        c(false, true, true),
    ];
    let t = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [2, 3, 7],
        [2, 7, 6],
        [1, 2, 6],
        [1, 6, 5],
        [0, 4, 7],
        [0, 7, 3],
    ];
    TriMesh::new(v, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_is_a_closed_ring_with_the_requested_radius() {
        let m = open_cylinder(Vec3::zeros(), 0.05, 0.1, 48, 4).unwrap();
        assert_eq!(m.num_triangles(), 2 * 48 * 4);
        assert_eq!(m.connected_components(), 1);
        // Only the two rims are boundary edges.
        assert_eq!(m.boundary_edges().count(), 2 * 48);
        for v in m.vertices() {
            assert!(((v.x * v.x + v.y * v.y).sqrt() - 0.05).abs() < 1e-12);
        }
        assert!(open_cylinder(Vec3::zeros(), -1.0, 0.1, 48, 1).is_err());
    }

    #[test]
    fn box_is_closed() {
        let m = closed_box(Vec3::zeros(), Vec3::new(1.0, 2.0, 3.0)).unwrap();
        assert_eq!(m.boundary_edges().count(), 0);
        assert_eq!(m.misoriented_edges(), 0);
    }
}
