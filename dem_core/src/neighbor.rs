//! Cell lists and Verlet pair lists.
//!
//! Particles are binned into cells no smaller than the largest cut-off (2 r_max + skin) and
//! sorted by cell, so a particle's neighbours are close in memory. Each pair is found once
//! (j > i), with the periodic image shift of j, and kept while no particle has moved more
//! than half the skin. Cost is linear in the particle count.
//!
//! A periodic axis needs at least two cells (a length of two cut-offs), so that at most one
//! image of a particle is within a cut-off of another. With exactly two cells the left and
//! right neighbour cell are the same cell: it is searched once and the image taken per pair
//! (the nearest one).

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
    /// Axes from the fastest-varying in the cell index to the slowest: by cell count,
    /// fewest first, so that the cells next to a cell, and so the partners of a particle
    /// sorted by cell, lie within a slab across the shortest two axes (about 10^3
    /// particles for a long soil bin, where x-fastest order gives a whole layer).
    axes: [usize; 3],
}

/// Errors of the neighbour search.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NeighborError {
    /// A periodic axis is shorter than two cut-offs: a particle could touch two images of
    /// another (or its own image).
    #[error("periodic axis {axis} is {length} m long, shorter than 2 cut-offs ({cutoff} m each, the largest diameter plus the skin): make the axis longer, the particles smaller or the skin thinner")]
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
            if domain.periodic[a] && dims[a] < 2 {
                return Err(NeighborError::PeriodicTooShort {
                    axis: a,
                    length: hi[a] - lo[a],
                    cutoff: min_cell,
                });
            }
        }
        let mut axes = [0, 1, 2];
        axes.sort_by_key(|&a| dims[a]);
        let mut grid = Self {
            lo,
            size,
            dims,
            periodic: domain.periodic,
            cell_start: Vec::new(),
            axes,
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
        self.index([self.coord(x, 0), self.coord(x, 1), self.coord(x, 2)])
    }

    /// Cell index of cell coordinates inside the grid.
    #[inline]
    fn index(&self, c: [i64; 3]) -> u32 {
        let [a, b, s] = self.axes;
        ((c[s] * self.dims[b] + c[b]) * self.dims[a] + c[a]) as u32
    }

    /// The particles in cell order, as old indices, and `cell_start` filled for that order:
    /// a counting sort, O(particles + cells) and stable, so the order is a pure function of
    /// the positions.
    pub fn sort_by_cell(&mut self, cells: &[u32]) -> Vec<u32> {
        let ncell = self.cell_start.len() - 1;
        let mut start = vec![0u32; ncell + 1];
        for &c in cells {
            start[c as usize + 1] += 1;
        }
        for k in 0..ncell {
            start[k + 1] += start[k];
        }
        let mut next = start.clone();
        let mut order = vec![0u32; cells.len()];
        for (i, &c) in cells.iter().enumerate() {
            let slot = &mut next[c as usize];
            order[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.cell_start = start;
        order
    }

    /// Neighbour cells of cell (cx,cy,cz), each once, with how j's image is found: the image
    /// code of the wrap on axes of three or more cells, and a mask of the periodic axes with
    /// only two cells, where a cell is both the left and the right neighbour and the image
    /// is picked per pair (the nearest one; the only one that can be within a cut-off).
    pub fn stencil(&self, cx: i64, cy: i64, cz: i64, out: &mut Vec<StencilCell>) {
        out.clear();
        let mut offsets = [[0i64; 3]; 3];
        let mut counts = [0usize; 3];
        let mut nearest = 0u8;
        for a in 0..3 {
            // With two cells on a periodic axis, offsets -1 and +1 reach the same cell.
            let two = self.periodic[a] && self.dims[a] == 2;
            if two {
                nearest |= 1 << a;
            }
            let list: &[i64] = if two { &[0, 1] } else { &[-1, 0, 1] };
            counts[a] = list.len();
            offsets[a][..list.len()].copy_from_slice(list);
        }
        let c0 = [cx, cy, cz];
        for &dz in &offsets[2][..counts[2]] {
            for &dy in &offsets[1][..counts[1]] {
                for &dx in &offsets[0][..counts[0]] {
                    let mut c = [cx + dx, cy + dy, cz + dz];
                    let mut s = [0i32; 3];
                    let mut ok = true;
                    for a in 0..3 {
                        if nearest & (1 << a) != 0 {
                            // The other cell or this one; the image is chosen per pair.
                            c[a] = (c0[a] + [dx, dy, dz][a]) % 2;
                        } else if c[a] < 0 || c[a] >= self.dims[a] {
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
                    let idx = self.index(c);
                    // j sits in the wrapped cell; its image is shifted by +s box lengths.
                    // Distinct offsets reach distinct cells (two-cell axes list each once).
                    let cell = StencilCell {
                        cell: idx,
                        code: image_code(s[0], s[1], s[2]),
                        nearest,
                    };
                    debug_assert!(!out.contains(&cell));
                    out.push(cell);
                }
            }
        }
    }

    /// Cell coordinates of a cell index.
    pub fn coords(&self, c: u32) -> (i64, i64, i64) {
        let (c, [a, b, s]) = (c as i64, self.axes);
        let mut out = [0i64; 3];
        out[a] = c % self.dims[a];
        out[b] = (c / self.dims[a]) % self.dims[b];
        out[s] = c / (self.dims[a] * self.dims[b]);
        (out[0], out[1], out[2])
    }
}

/// One cell of a stencil (see [`CellGrid::stencil`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct StencilCell {
    /// Cell index.
    pub cell: u32,
    /// Image code of the wrap on the axes with three or more cells.
    pub code: u8,
    /// Bit a set: on axis a (two cells, periodic) the image is the nearest one, per pair.
    pub nearest: u8,
}

/// Candidate pairs found by one build, in CSR form by the first particle.
#[derive(Clone, Debug, Default)]
pub(crate) struct PairCandidates {
    pub start: Vec<u32>,
    pub j: Vec<u32>,
    pub shift: Vec<u8>,
}

/// The particles of a stencil's cells, in stencil order, each with the position of its image.
#[derive(Default)]
struct Near {
    j: Vec<u32>,
    code: Vec<u8>,
    x: Vec<Vec3>,
    r: Vec<f64>,
}

impl Near {
    fn fill(&mut self, p: &Particles, grid: &CellGrid, stencil: &[StencilCell], shift: &[Vec3]) {
        self.j.clear();
        self.code.clear();
        self.x.clear();
        self.r.clear();
        for (sc, &sh) in stencil.iter().zip(shift) {
            let (s, e) = (
                grid.cell_start[sc.cell as usize],
                grid.cell_start[sc.cell as usize + 1],
            );
            for j in s..e {
                self.j.push(j);
                self.code.push(sc.code);
                // The same sum as the per-pair test's, so the same bits.
                self.x.push(p.pos[j as usize] + sh);
                self.r.push(p.radius[j as usize]);
            }
        }
    }

    /// Appends i's partners j > i within the cut-off, in stencil order. Every entry is
    /// written and kept only when it passes: no hard-to-predict branch.
    #[inline]
    fn scan(&self, i: u32, xi: Vec3, ri: f64, skin: f64, js: &mut Vec<u32>, codes: &mut Vec<u8>) {
        let base = js.len();
        js.resize(base + self.j.len(), 0);
        codes.resize(base + self.j.len(), 0);
        let (out_j, out_c) = (&mut js[base..], &mut codes[base..]);
        let mut len = 0;
        for k in 0..self.j.len() {
            let (j, x, r) = (self.j[k], self.x[k], self.r[k]);
            let d = xi - x;
            let cut = ri + r + skin;
            let keep = (j > i) & (d.norm_squared() < cut * cut);
            out_j[len] = j;
            out_c[len] = self.code[k];
            len += keep as usize;
        }
        js.truncate(base + len);
        codes.truncate(base + len);
    }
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
    let lengths = domain.lengths();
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
            let mut stencil_shift = [Vec3::zeros(); 27];
            // The partners of the current cell's particles, in stencil order with their
            // images' positions: one flat scan per particle instead of a short loop per cell.
            let mut near = Near::default();
            let mut flat = false;
            let mut last_cell = u32::MAX;
            #[allow(clippy::needless_range_loop)]
            for i in lo..hi {
                let ci = cells[i];
                if ci != last_cell {
                    let (cx, cy, cz) = grid.coords(ci);
                    grid.stencil(cx, cy, cz, &mut stencil);
                    // A lower cell's particles all precede i (sorted by cell): no pair owned
                    // by i there, so those cells are dropped (the order of the rest is kept).
                    stencil.retain(|sc| sc.cell >= ci);
                    for (sh, sc) in stencil_shift.iter_mut().zip(&stencil) {
                        *sh = domain.image_shift(sc.code);
                    }
                    flat = stencil.iter().all(|sc| sc.nearest == 0);
                    if flat {
                        near.fill(p, grid, &stencil, &stencil_shift);
                    }
                    last_cell = ci;
                }
                let xi = p.pos[i];
                let ri = p.radius[i];
                let before = js.len();
                if flat {
                    near.scan(i as u32, xi, ri, skin, &mut js, &mut shifts);
                    counts.push((js.len() - before) as u32);
                    continue;
                }
                for (sc, &shift) in stencil.iter().zip(&stencil_shift) {
                    let (s, e) = (
                        grid.cell_start[sc.cell as usize],
                        grid.cell_start[sc.cell as usize + 1],
                    );
                    // Each unordered pair once, owned by the lower index: a cell's particles
                    // are contiguous, so j > i cuts the range. Only a grid with a two-cell
                    // periodic axis comes here, and there every cell takes the nearest image.
                    let first = (i as u32 + 1).max(s);
                    let (fx, fy, fz) = crate::domain::decode_image(sc.code);
                    for j in first..e {
                        let ju = j as usize;
                        let mut img = [fx, fy, fz];
                        let mut d = xi - p.pos[ju];
                        for a in 0..3 {
                            if sc.nearest & (1 << a) != 0 {
                                // Positions are wrapped, so |d| < L and one shift suffices.
                                let half = 0.5 * lengths[a];
                                img[a] = if d[a] > half {
                                    1
                                } else if d[a] < -half {
                                    -1
                                } else {
                                    0
                                };
                                d[a] -= img[a] as f64 * lengths[a];
                            } else {
                                d[a] -= shift[a];
                            }
                        }
                        let cut = ri + p.radius[ju] + skin;
                        if d.norm_squared() < cut * cut {
                            js.push(j);
                            shifts.push(image_code(img[0], img[1], img[2]));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::ContactLaw;
    use crate::domain::{decode_image, NO_SHIFT};
    use crate::material::{Material, MaterialTable, PairCoefficients};
    use crate::particles::ParticleInit;
    use crate::simulation::{SimulationBuilder, TimeStep};
    use rand::{Rng, SeedableRng};
    use std::collections::BTreeSet;

    const R: f64 = 0.01;
    const SKIN: f64 = 0.004;

    /// A loose random packing (overlaps up to 10 % of a radius) in `domain`, with a touching
    /// pair straddling the y boundary and one straddling the x boundary.
    fn packing(domain: &Domain, n: usize, seed: u64) -> Vec<ParticleInit> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (lo, l) = (Vec3::from(domain.lo), domain.lengths());
        let mut out: Vec<ParticleInit> = vec![
            ParticleInit::at_rest(0, lo + Vec3::new(0.3 * l.x, 0.4 * R, 0.5 * l.z), R, 0),
            ParticleInit::at_rest(1, lo + Vec3::new(0.3 * l.x, l.y - 1.5 * R, 0.5 * l.z), R, 0),
            ParticleInit::at_rest(2, lo + Vec3::new(0.5 * R, 0.7 * l.y, 0.2 * l.z), R, 0),
            ParticleInit::at_rest(3, lo + Vec3::new(l.x - 1.4 * R, 0.7 * l.y, 0.2 * l.z), R, 0),
        ];
        let mut tries = 0;
        while out.len() < n && tries < 100_000 {
            tries += 1;
            let r = R * rng.random_range(0.7..1.0);
            let x = lo
                + Vec3::new(
                    rng.random_range(0.0..l.x),
                    rng.random_range(0.0..l.y),
                    rng.random_range(0.0..l.z),
                );
            let clear = out.iter().all(|q| {
                let mut d = x - q.pos;
                for a in 0..3 {
                    if domain.periodic[a] {
                        d[a] -= (d[a] / l[a]).round() * l[a];
                    }
                }
                d.norm() > 0.9 * (r + q.radius)
            });
            if clear {
                let mut p = ParticleInit::at_rest(out.len() as u64, x, r, 0);
                p.vel = Vec3::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                );
                p.omega = p.vel * 20.0;
                out.push(p);
            }
        }
        out
    }

    /// Candidate pairs (id, id, image of the second seen from the first) of a build.
    fn candidates(p: &Particles, domain: &Domain) -> (CellGrid, BTreeSet<(u64, u64, u8)>) {
        let cutoff = 2.0 * p.max_radius() + SKIN;
        let (mut grid, cells) = CellGrid::new(p, domain, cutoff).unwrap();
        let order = grid.sort_by_cell(&cells);
        let mut sorted = p.clone();
        sorted.permute(&order);
        let sorted_cells: Vec<u32> = order.iter().map(|&k| cells[k as usize]).collect();
        let c = build_pairs(&sorted, &grid, &sorted_cells, domain, SKIN);
        let mut set = BTreeSet::new();
        for i in 0..sorted.len() {
            for k in c.start[i] as usize..c.start[i + 1] as usize {
                let (a, b) = (sorted.id[i], sorted.id[c.j[k] as usize]);
                let code = c.shift[k];
                let fresh = if a < b {
                    set.insert((a, b, code))
                } else {
                    set.insert((b, a, crate::domain::invert_image(code)))
                };
                assert!(fresh, "pair {a}-{b} found twice");
            }
        }
        (grid, set)
    }

    /// All pairs within the cut-off by brute force, with the nearest image.
    fn brute_force(p: &Particles, domain: &Domain) -> BTreeSet<(u64, u64, u8)> {
        let l = domain.lengths();
        let mut set = BTreeSet::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let mut d = p.pos[i] - p.pos[j];
                let mut s = [0i32; 3];
                for a in 0..3 {
                    if domain.periodic[a] {
                        s[a] = (d[a] / l[a]).round() as i32;
                        d[a] -= s[a] as f64 * l[a];
                    }
                }
                if d.norm() < p.radius[i] + p.radius[j] + SKIN {
                    let (a, b) = (p.id[i], p.id[j]);
                    let code = image_code(s[0], s[1], s[2]);
                    if a < b {
                        set.insert((a, b, code));
                    } else {
                        set.insert((b, a, crate::domain::invert_image(code)));
                    }
                }
            }
        }
        set
    }

    fn particles(init: &[ParticleInit]) -> Particles {
        let mut p = Particles::default();
        for q in init {
            p.push(*q, 2600.0);
        }
        p
    }

    #[test]
    fn counting_sort_by_cell_is_the_stable_sort_and_fills_the_cell_starts() {
        let domain = Domain {
            lo: [0.0, 0.0, 0.0],
            hi: [0.2, 0.15, 0.1],
            periodic: [true, false, true],
        };
        let p = particles(&packing(&domain, 300, 7));
        let (mut grid, cells) = CellGrid::new(&p, &domain, 2.0 * R + SKIN).unwrap();
        let mut expected: Vec<u32> = (0..p.len() as u32).collect();
        expected.sort_by_key(|&k| cells[k as usize]);
        // Cell c's particles start after all those in lower cells.
        let starts: Vec<u32> = (0..grid.cell_start.len())
            .map(|c| cells.iter().filter(|&&x| (x as usize) < c).count() as u32)
            .collect();
        assert!(
            cells.windows(2).any(|w| w[0] > w[1]),
            "input already in cell order"
        );
        let order = grid.sort_by_cell(&cells);
        assert_eq!(order, expected);
        assert_eq!(grid.cell_start, starts);
    }

    #[test]
    fn two_cells_per_periodic_axis_find_exactly_the_brute_force_pairs() {
        let cut = 2.0 * R + SKIN;
        // x: 2 cells, y: 2 cells (both periodic), z: open.
        let d = Domain {
            lo: [0.0, -0.05, 0.0],
            hi: [2.5 * cut, -0.05 + 2.2 * cut, 0.1],
            periodic: [true, true, false],
        };
        let p = particles(&packing(&d, 60, 7));
        let (grid, found) = candidates(&p, &d);
        assert_eq!(
            &grid.dims[..2],
            &[2, 2],
            "the case must have two cells per periodic axis"
        );
        let expect = brute_force(&p, &d);
        assert_eq!(found, expect);
        let across = |axis: usize| {
            found.iter().any(|&(_, _, c)| {
                let s = decode_image(c);
                [s.0, s.1, s.2][axis] != 0
            })
        };
        assert!(
            across(0) && across(1),
            "pairs across both boundaries expected"
        );
        // Three and more cells keep working the same way.
        let wide = Domain {
            hi: [5.0 * cut, -0.05 + 3.3 * cut, 0.1],
            ..d
        };
        let p = particles(&packing(&wide, 120, 8));
        let (grid, found) = candidates(&p, &wide);
        assert_eq!(&grid.dims[..2], &[5, 3]);
        assert_eq!(found, brute_force(&p, &wide));
        assert!(found.iter().any(|&(_, _, c)| c != NO_SHIFT));
    }

    #[test]
    fn one_cell_per_periodic_axis_is_a_clear_error() {
        let cut = 2.0 * R + SKIN;
        let d = Domain {
            lo: [0.0; 3],
            hi: [1.9 * cut, 0.2, 0.2],
            periodic: [true, false, false],
        };
        let p = particles(&[ParticleInit::at_rest(5, Vec3::new(0.01, 0.1, 0.1), R, 0)]);
        let e = CellGrid::new(&p, &d, cut).unwrap_err();
        assert!(matches!(e, NeighborError::PeriodicTooShort { axis: 0, .. }));
        let msg = e.to_string();
        assert!(
            msg.contains("periodic axis 0") && msg.contains("2 cut-offs"),
            "{msg}"
        );
    }

    #[test]
    fn two_cell_periodic_box_gives_the_forces_of_the_same_system_with_more_cells() {
        // The periodic 2-cell box, and the same system as two copies side by side in a box
        // twice as long (4 cells): every particle and its copy must feel the forces of the
        // small box, contacts through the wrap included.
        let cut = 2.0 * R + SKIN;
        let small = Domain {
            lo: [0.0; 3],
            hi: [0.09, 2.3 * cut, 0.05],
            periodic: [false, true, false],
        };
        let init = packing(&small, 100, 11);
        let mut big = small;
        big.hi[1] = small.lo[1] + 2.0 * (small.hi[1] - small.lo[1]);
        let n = init.len() as u64;
        let l = small.hi[1] - small.lo[1];
        let doubled: Vec<ParticleInit> = init
            .iter()
            .copied()
            .chain(init.iter().map(|q| ParticleInit {
                id: q.id + n,
                pos: q.pos + Vec3::new(0.0, l, 0.0),
                ..*q
            }))
            .collect();
        let mut m = Material::new("m", 2600.0, 1e7, 0.3);
        m.defaults = PairCoefficients {
            restitution: 0.5,
            friction: 0.4,
            rolling_friction: 0.1,
            cohesion_scale: 1.0,
        };
        let run = |d: Domain, ps: Vec<ParticleInit>| {
            let table = MaterialTable::new(vec![m.clone()], &[]).unwrap();
            let law = ContactLaw::liggghts_bench(
                crate::contact::RollingModel::from_name("epsd2").unwrap(),
            );
            let mut sim = SimulationBuilder::new(table, law, d)
                .gravity(Vec3::zeros())
                .time_step(TimeStep::Fixed(2e-6))
                .skin(SKIN)
                .particles(ps)
                .build()
                .unwrap();
            sim.run(20).unwrap();
            sim
        };
        let a = run(small, init.clone());
        let b = run(big, doubled);
        assert!(
            a.stats().pair_contacts > 10,
            "too few contacts: {}",
            a.stats().pair_contacts
        );
        assert_eq!(2 * a.stats().pair_contacts, b.stats().pair_contacts);
        let (pa, pb) = (&a.particles, &b.particles);
        let mut across = 0;
        for k in 0..pa.len() {
            let id = pa.id[k];
            for copy in [id, id + n] {
                let q = pb.index_of(copy).unwrap();
                for (x, y) in [(pa.force[k], pb.force[q]), (pa.torque[k], pb.torque[q])] {
                    assert!(
                        (x - y).norm() <= 1e-9 * (1.0 + x.norm()),
                        "particle {id}: {x:?} vs {y:?}"
                    );
                }
                let mut dy = pa.pos[k].y - pb.pos[q].y;
                dy -= (dy / l).round() * l;
                assert!(dy.abs() < 1e-12 && (pa.vel[k] - pb.vel[q]).norm() < 1e-9);
            }
            if pa.force[k].norm() > 0.0
                && (pa.pos[k].y < small.lo[1] + R || pa.pos[k].y > small.hi[1] - R)
            {
                across += 1;
            }
        }
        assert!(across > 0, "no contact across the periodic boundary");
    }
}
