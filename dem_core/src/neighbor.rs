//! Cell lists and Verlet pair lists.
//!
//! Particles are binned into cells no smaller than the largest cut-off (2 r_max + skin) and
//! sorted by cell, so a particle's neighbours are close in memory. Each pair is found once
//! (j > i), with the periodic image shift of j, and kept while no particle has moved more
//! than half the skin. Cost is linear in the particle count.

use crate::domain::{image_code, Domain};
use crate::particles::Particles;
use nalgebra::Vector3;
use rayon::prelude::*;

type Vec3 = Vector3<f64>;

/// A uniform grid of cells over the particles.
#[derive(Clone, Debug)]
pub(crate) struct CellGrid {
    pub lo: Vec3,
    pub size: Vec3,
    pub dims: [i64; 3],
    pub periodic: [bool; 3],
    /// Cell c holds sorted particle indices cell_start[c]..cell_start[c+1].
    pub cell_start: Vec<u32>,
}

/// Errors of the neighbour search.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NeighborError {
    /// A periodic axis is shorter than three cut-offs, so a pair could meet twice.
    #[error("periodic axis {axis} is {length} m long, shorter than 3 cut-offs ({cutoff} m each): enlarge the box or use smaller particles")]
    PeriodicTooShort {
        /// Axis index.
        axis: usize,
        /// Box length.
        length: f64,
        /// Cut-off distance.
        cutoff: f64,
    },
    /// A particle position is NaN or infinite.
    #[error("particle {id} has a non-finite position {pos:?}: the simulation blew up (time step too large?) or the input is bad")]
    NonFinite {
        /// Particle id.
        id: u64,
        /// Its position.
        pos: [f64; 3],
    },
}

impl CellGrid {
    /// Sizes a grid for these particles; returns it with each particle's cell index.
    pub fn new(
        p: &Particles,
        domain: &Domain,
        min_cell: f64,
    ) -> Result<(Self, Vec<u32>), NeighborError> {
        let n = p.len();
        let mut lo = Vec3::from(domain.lo);
        let mut hi = Vec3::from(domain.hi);
        if let Some(bad) = p.pos.iter().position(|x| !x.iter().all(|c| c.is_finite())) {
            return Err(NeighborError::NonFinite {
                id: p.id[bad],
                pos: [p.pos[bad].x, p.pos[bad].y, p.pos[bad].z],
            });
        }
        for a in 0..3 {
            if !domain.periodic[a] && n > 0 {
                let (mn, mx) = p
                    .pos
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(mn, mx), x| {
                        (mn.min(x[a]), mx.max(x[a]))
                    });
                lo[a] = mn - 1e-9;
                hi[a] = mx + 1e-9;
            }
        }
        let mut dims = [1i64; 3];
        let mut size = Vec3::zeros();
        // Cap the cell count so a few escaped particles cannot blow up memory.
        let max_cells = (8 * n.max(1) + 64) as f64;
        // Only the open axes' cells grow when capping: a periodic axis keeps cells no larger
        // than needed, so a far-flung particle on an open axis cannot break its wrap.
        let mut cell = [min_cell; 3];
        loop {
            let mut total = 1.0;
            for a in 0..3 {
                let len = (hi[a] - lo[a]).max(cell[a]);
                let d = (len / cell[a]).floor().max(1.0);
                dims[a] = d as i64;
                size[a] = len / d;
                total *= d;
            }
            if total <= max_cells || (0..3).all(|a| domain.periodic[a]) {
                break;
            }
            for (c, periodic) in cell.iter_mut().zip(domain.periodic) {
                if !periodic {
                    *c *= 1.25;
                }
            }
        }
        for a in 0..3 {
            if domain.periodic[a] && dims[a] < 3 {
                return Err(NeighborError::PeriodicTooShort {
                    axis: a,
                    length: hi[a] - lo[a],
                    cutoff: min_cell,
                });
            }
        }
        let mut grid = Self {
            lo,
            size,
            dims,
            periodic: domain.periodic,
            cell_start: Vec::new(),
        };
        let cells: Vec<u32> = p.pos.par_iter().map(|x| grid.cell_of(x)).collect();
        let ncell = (dims[0] * dims[1] * dims[2]) as usize;
        grid.cell_start = vec![0; ncell + 1];
        Ok((grid, cells))
    }

    #[inline]
    fn coord(&self, x: &Vec3, a: usize) -> i64 {
        let c = ((x[a] - self.lo[a]) / self.size[a]).floor() as i64;
        c.clamp(0, self.dims[a] - 1)
    }

    #[inline]
    pub fn cell_of(&self, x: &Vec3) -> u32 {
        let (cx, cy, cz) = (self.coord(x, 0), self.coord(x, 1), self.coord(x, 2));
        ((cz * self.dims[1] + cy) * self.dims[0] + cx) as u32
    }

    /// Fills `cell_start` from the (sorted) cell index of every particle.
    pub fn fill_starts(&mut self, sorted_cells: &[u32]) {
        let ncell = self.cell_start.len() - 1;
        let mut counts = vec![0u32; ncell + 1];
        for &c in sorted_cells {
            counts[c as usize + 1] += 1;
        }
        for k in 0..ncell {
            counts[k + 1] += counts[k];
        }
        self.cell_start = counts;
    }

    /// Neighbour cells of cell (cx,cy,cz) with the image code of the wrap, without repeats.
    pub fn stencil(&self, cx: i64, cy: i64, cz: i64, out: &mut Vec<(u32, u8)>) {
        out.clear();
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let mut c = [cx + dx, cy + dy, cz + dz];
                    let mut s = [0i32; 3];
                    let mut ok = true;
                    for a in 0..3 {
                        if c[a] < 0 || c[a] >= self.dims[a] {
                            if self.periodic[a] {
                                s[a] = if c[a] < 0 { -1 } else { 1 };
                                c[a] = c[a].rem_euclid(self.dims[a]);
                            } else {
                                ok = false;
                            }
                        }
                    }
                    if !ok {
                        continue;
                    }
                    let idx = ((c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]) as u32;
                    // j sits in the wrapped cell; its image is shifted by +s box lengths.
                    let code = image_code(s[0], s[1], s[2]);
                    if !out.contains(&(idx, code)) {
                        out.push((idx, code));
                    }
                }
            }
        }
    }

    /// Cell coordinates of a cell index.
    pub fn coords(&self, c: u32) -> (i64, i64, i64) {
        let c = c as i64;
        (
            c % self.dims[0],
            (c / self.dims[0]) % self.dims[1],
            c / (self.dims[0] * self.dims[1]),
        )
    }
}

/// Candidate pairs found by one build, in CSR form by the first particle.
#[derive(Clone, Debug, Default)]
pub(crate) struct PairCandidates {
    pub start: Vec<u32>,
    pub j: Vec<u32>,
    pub shift: Vec<u8>,
}

/// Finds every pair (i < j) whose surfaces are within `skin`, particles sorted by cell.
pub(crate) fn build_pairs(
    p: &Particles,
    grid: &CellGrid,
    cells: &[u32],
    domain: &Domain,
    skin: f64,
) -> PairCandidates {
    let n = p.len();
    const CHUNK: usize = 512;
    let parts: Vec<(Vec<u32>, Vec<u32>, Vec<u8>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|chunk| {
            let lo = chunk * CHUNK;
            let hi = (lo + CHUNK).min(n);
            let mut counts = Vec::with_capacity(hi - lo);
            let mut js = Vec::with_capacity((hi - lo) * 8);
            let mut shifts = Vec::with_capacity((hi - lo) * 8);
            let mut stencil = Vec::with_capacity(27);
            let mut last_cell = u32::MAX;
            #[allow(clippy::needless_range_loop)]
            for i in lo..hi {
                let ci = cells[i];
                if ci != last_cell {
                    let (cx, cy, cz) = grid.coords(ci);
                    grid.stencil(cx, cy, cz, &mut stencil);
                    last_cell = ci;
                }
                let xi = p.pos[i];
                let ri = p.radius[i];
                let before = js.len();
                for &(c, code) in &stencil {
                    let shift = domain.image_shift(code);
                    let (s, e) = (grid.cell_start[c as usize], grid.cell_start[c as usize + 1]);
                    let first = if c == ci && code == crate::domain::NO_SHIFT {
                        (i as u32 + 1).max(s)
                    } else {
                        s
                    };
                    for j in first..e {
                        let ju = j as usize;
                        // Each unordered pair once, owned by the lower index; a self-image
                        // through a wrap cannot occur with at least 3 cells per periodic axis.
                        if ju <= i {
                            continue;
                        }
                        let d = xi - (p.pos[ju] + shift);
                        let cut = ri + p.radius[ju] + skin;
                        if d.norm_squared() < cut * cut {
                            js.push(j);
                            shifts.push(code);
                        }
                    }
                }
                counts.push((js.len() - before) as u32);
            }
            (counts, js, shifts)
        })
        .collect();
    let total: usize = parts.iter().map(|p| p.1.len()).sum();
    let mut out = PairCandidates {
        start: Vec::with_capacity(n + 1),
        j: Vec::with_capacity(total),
        shift: Vec::with_capacity(total),
    };
    out.start.push(0);
    let mut acc = 0u32;
    for (counts, js, shifts) in parts {
        for c in counts {
            acc += c;
            out.start.push(acc);
        }
        out.j.extend(js);
        out.shift.extend(shifts);
    }
    out
}
