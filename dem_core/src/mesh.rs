//! TEMPORARY stand-in until the real mesh module lands (brute force, no dedup).
use nalgebra::Vector3;
type Vec3 = Vector3<f64>;
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("bad mesh")]
    Bad,
}
#[derive(Clone, Debug)]
pub struct TriMesh {
    v: Vec<Vec3>,
    t: Vec<[u32; 3]>,
}
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    Face(u32),
    Edge(u32),
    Vertex(u32),
}
#[derive(Clone, Copy, Debug)]
pub struct MeshContact {
    pub point: Vec3,
    pub normal: Vec3,
    pub distance: f64,
    pub feature: Feature,
    pub triangle: u32,
}
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TriRegion {
    Face,
    Edge(u8),
    Vertex(u8),
}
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
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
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
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, TriRegion::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, TriRegion::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, TriRegion::Face)
}
impl TriMesh {
    pub fn new(v: Vec<Vec3>, t: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        Ok(Self { v, t })
    }
    pub fn read_stl<R: std::io::Read + std::io::Seek>(r: &mut R) -> Result<Self, MeshError> {
        let m = stl_io::read_stl(r).map_err(|_| MeshError::Bad)?;
        Ok(Self {
            v: m.vertices
                .iter()
                .map(|v| Vec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
                .collect(),
            t: m.faces
                .iter()
                .map(|f| {
                    [
                        f.vertices[0] as u32,
                        f.vertices[1] as u32,
                        f.vertices[2] as u32,
                    ]
                })
                .collect(),
        })
    }
    pub fn vertices(&self) -> &[Vec3] {
        &self.v
    }
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.t
    }
    pub fn num_triangles(&self) -> usize {
        self.t.len()
    }
    pub fn triangle_aabb(&self, pos: &[Vec3], t: u32) -> (Vec3, Vec3) {
        let [a, b, c] = self.t[t as usize];
        let (a, b, c) = (pos[a as usize], pos[b as usize], pos[c as usize]);
        (a.inf(&b).inf(&c), a.sup(&b).sup(&c))
    }
    pub fn sphere_contacts(
        &self,
        pos: &[Vec3],
        centre: Vec3,
        radius: f64,
        cands: &[u32],
        out: &mut Vec<MeshContact>,
    ) {
        out.clear();
        let mut best: Option<MeshContact> = None;
        for &t in cands {
            let [a, b, c] = self.t[t as usize];
            let (q, _) = closest_point_on_triangle(
                centre,
                pos[a as usize],
                pos[b as usize],
                pos[c as usize],
            );
            let d = (centre - q).norm();
            if d < radius && best.is_none_or(|b| d < b.distance) {
                best = Some(MeshContact {
                    point: q,
                    normal: (centre - q) / d,
                    distance: d,
                    feature: Feature::Face(t),
                    triangle: t,
                });
            }
        }
        out.extend(best);
    }
}
