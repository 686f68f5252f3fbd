//! Two contacts at a time: the Hertz–Mindlin laws of the benchmark (Hertz normal part,
//! Mindlin total form, no/cdt/epsd2 rolling) and the clay's law (hysteretic spring with
//! linear cohesion, Mindlin incremental form, epsd2 rolling) evaluated on pairs of contacts
//! in SIMD lanes (`wide::f64x2`: SSE2 on x86-64, plain arrays elsewhere).
//!
//! A contact loop is latency-bound: each contact is a chain of square roots and divisions.
//! Two contacts per instruction halve the arithmetic and run two chains side by side. Every
//! lane performs exactly the floating-point operations of the scalar parts, in the same order
//! (branches become blends of both outcomes), so the results are bit-identical to the scalar
//! kernel: `tests` checks it on random contacts covering every branch.

use super::{
    ConstantTorqueRolling, ElasticPlasticRolling, HertzNormal, Kernel, NoRolling, RollingSide,
};
use super::{HistorySlice, HystereticLinear, MindlinIncremental, MindlinTotal};
use super::{NormalSide, TangentialSide};
use crate::material::PairParams;
use wide::{f64x2, CmpGe, CmpGt, CmpLe, CmpLt};

/// Two f64 lanes.
pub(crate) type F2 = f64x2;

/// −x, flipping the sign bit like scalar negation (`wide`'s `-x` is `0 − x`, which differs
/// for ±0).
#[inline(always)]
fn neg(x: F2) -> F2 {
    x ^ F2::splat(-0.0)
}

/// A 3-vector per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct V2 {
    pub x: F2,
    pub y: F2,
    pub z: F2,
}

impl V2 {
    /// Both lanes from two vectors.
    #[inline(always)]
    pub fn new(a: [f64; 3], b: [f64; 3]) -> Self {
        V2 {
            x: F2::new([a[0], b[0]]),
            y: F2::new([a[1], b[1]]),
            z: F2::new([a[2], b[2]]),
        }
    }

    /// Zero in both lanes.
    #[inline(always)]
    pub fn zero() -> Self {
        V2 {
            x: F2::ZERO,
            y: F2::ZERO,
            z: F2::ZERO,
        }
    }

    /// Lane `l`.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> [f64; 3] {
        [
            self.x.to_array()[l],
            self.y.to_array()[l],
            self.z.to_array()[l],
        ]
    }

    #[inline(always)]
    pub(crate) fn dot(self, o: V2) -> F2 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    fn norm_squared(self) -> F2 {
        self.dot(self)
    }

    /// `v − n (v·n)`, as `contact::tangential_part`.
    #[inline(always)]
    fn tangential_part(self, n: V2) -> V2 {
        let d = self.dot(n);
        V2 {
            x: self.x - n.x * d,
            y: self.y - n.y * d,
            z: self.z - n.z * d,
        }
    }

    #[inline(always)]
    pub(crate) fn scale(self, s: F2) -> V2 {
        V2 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    #[inline(always)]
    pub(crate) fn add(self, o: V2) -> V2 {
        V2 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    pub(crate) fn sub(self, o: V2) -> V2 {
        V2 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    #[inline(always)]
    fn neg(self) -> V2 {
        V2 {
            x: neg(self.x),
            y: neg(self.y),
            z: neg(self.z),
        }
    }

    /// `self × b`, nalgebra's formula.
    #[inline(always)]
    pub(crate) fn cross(self, b: V2) -> V2 {
        V2 {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }

    /// Per lane: `t` where `mask` is set, else `f`.
    #[inline(always)]
    fn blend(mask: F2, t: V2, f: V2) -> V2 {
        V2 {
            x: mask.blend(t.x, f.x),
            y: mask.blend(t.y, f.y),
            z: mask.blend(t.z, f.z),
        }
    }
}

/// Kinematics of two contacts (see [`super::ContactKinematics`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Kin2 {
    pub normal: V2,
    pub overlap: F2,
    pub r_eff: F2,
    pub m_eff: F2,
    pub vn: F2,
    pub vt: V2,
    pub omega_rel: V2,
}

/// The pair constants the lane laws use, per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Par2 {
    pub youngs_eff: F2,
    pub shear_eff: F2,
    pub beta: F2,
    pub friction: F2,
    pub rolling_friction: F2,
}

impl Par2 {
    /// From the two contacts' pair constants.
    #[inline(always)]
    pub fn new(a: &PairParams, b: &PairParams) -> Self {
        Par2 {
            youngs_eff: F2::new([a.youngs_eff, b.youngs_eff]),
            shear_eff: F2::new([a.shear_eff, b.shear_eff]),
            beta: F2::new([a.beta, b.beta]),
            friction: F2::new([a.friction, b.friction]),
            rolling_friction: F2::new([a.rolling_friction, b.rolling_friction]),
        }
    }
}

/// The history fields the lane laws use.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hist2 {
    pub tangential: V2,
    pub rolling: V2,
}

/// What two contacts produce: force on i, torque on i, torque on j (the force on j is −f).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Out2 {
    pub force: V2,
    pub torque_i: V2,
    pub torque_j: V2,
}

/// A rolling part with a lane version.
pub(crate) trait LaneRolling: RollingSide {
    /// As [`RollingSide::torque`], for two contacts; `load` and `st` come from the normal
    /// and tangential parts.
    fn torque2(&self, k: &Kin2, p: &Par2, load: F2, st: F2, h: &mut V2, dt: F2) -> V2;
}

impl LaneRolling for NoRolling {
    #[inline(always)]
    fn torque2(&self, _: &Kin2, _: &Par2, _: F2, _: F2, _: &mut V2, _: F2) -> V2 {
        V2::zero()
    }
}

impl LaneRolling for ConstantTorqueRolling {
    #[inline(always)]
    fn torque2(&self, k: &Kin2, p: &Par2, load: F2, _: F2, _: &mut V2, _: F2) -> V2 {
        let w = k.omega_rel.tangential_part(k.normal);
        let wn = w.norm_squared().sqrt();
        let t = w.neg().scale(p.rolling_friction * k.r_eff * load / wn);
        V2::blend(wn.cmp_le(F2::splat(1e-300)), V2::zero(), t)
    }
}

impl LaneRolling for ElasticPlasticRolling {
    #[inline(always)]
    fn torque2(&self, k: &Kin2, p: &Par2, load: F2, st: F2, h: &mut V2, dt: F2) -> V2 {
        let kr = st * k.r_eff * k.r_eff;
        let w = k.omega_rel.tangential_part(k.normal);
        let m = h.tangential_part(k.normal).add(w.scale(kr * dt));
        let limit = p.rolling_friction * k.r_eff * load;
        let m2 = m.norm_squared();
        let cap = m2.cmp_gt(limit * limit);
        // The cap (a square root and a division) only where a lane exceeds it.
        let m = if cap.any() {
            V2::blend(cap, m.scale(limit / m2.sqrt()), m)
        } else {
            m
        };
        *h = m;
        m.neg()
    }
}

impl<R: LaneRolling> Kernel<HertzNormal, MindlinTotal, R> {
    /// As [`Kernel::evaluate`] followed by the pair loop's force and torque sums, for two
    /// contacts (the second lane may repeat the first), updating `h`. The history steps are
    /// the caller's to count.
    #[inline(always)]
    pub fn evaluate2(&self, k: &Kin2, li: F2, lj: F2, p: &Par2, h: &mut Hist2, dt: F2) -> Out2 {
        let c = F2::splat(-2.0 * (5.0f64 / 6.0).sqrt());
        // Hertz (`HertzNormal::response`).
        let a = (k.r_eff * k.overlap).sqrt();
        let sn = F2::splat(2.0) * p.youngs_eff * a;
        let kn = F2::splat(2.0 / 3.0) * sn;
        let gamma = c * p.beta * (sn * k.m_eff).sqrt();
        let mut fn_ = kn * k.overlap - gamma * k.vn;
        if self.normal.clipped {
            fn_ = fn_.cmp_lt(F2::ZERO).blend(F2::ZERO, fn_);
        }
        let load = fn_.abs();
        // Mindlin, total form (`MindlinTotal::force`).
        let st = F2::splat(8.0) * p.shear_eff * a;
        let limit = p.friction * load;
        let xi = h.tangential.tangential_part(k.normal).add(k.vt.scale(dt));
        let spring = xi.scale(neg(st));
        let s2 = spring.norm_squared();
        let slip = s2.cmp_gt(limit * limit);
        // The sticking force (its damping needs a square root) unless both lanes slide.
        let ft_stick = if slip.all() {
            V2::zero()
        } else {
            let gamma_t = c * p.beta * (st * k.m_eff).sqrt();
            spring.sub(k.vt.scale(gamma_t))
        };
        // The sliding branch (a square root and four divisions) only where a lane slides:
        // the blends below pick the sticking values in both lanes otherwise.
        let ft = if slip.any() {
            let ft_slip = spring.scale(limit / s2.sqrt());
            let xi_slip = V2::blend(
                st.cmp_gt(F2::ZERO),
                V2 {
                    x: neg(ft_slip.x) / st,
                    y: neg(ft_slip.y) / st,
                    z: neg(ft_slip.z) / st,
                },
                V2::zero(),
            );
            h.tangential = V2::blend(slip, xi_slip, xi);
            V2::blend(slip, ft_slip, ft_stick)
        } else {
            h.tangential = xi;
            ft_stick
        };
        let rt = self.rolling.torque2(k, p, load, st, &mut h.rolling, dt);
        // The pair loop's sums (`pair_chunk`).
        let arm = k.normal.cross(ft);
        let force = k.normal.scale(fn_).add(ft);
        Out2 {
            force,
            torque_i: arm.neg().scale(li).add(rt),
            torque_j: arm.neg().scale(lj).sub(rt),
        }
    }
}

/// A law with a two-contact form, for the batched pair loop: how it reads and writes the
/// history columns of two contacts, and its forces for both. Every lane performs the
/// operations of the scalar kernel ([`LaneLaw::scalar`]) in its order, so the same bits.
pub(crate) trait LaneLaw: Copy + Sync {
    /// Normal part of the scalar kernel.
    type N: NormalSide;
    /// Tangential part of the scalar kernel.
    type T: TangentialSide;
    /// Rolling part of the scalar kernel.
    type R: RollingSide;
    /// The history fields the law uses, for two contacts.
    type Hist: Copy;
    /// The same law as a scalar kernel (for loops without a lane form).
    fn scalar(&self) -> Kernel<Self::N, Self::T, Self::R>;
    /// The histories of contacts `ka` and `kz`.
    fn load2(&self, c: &HistorySlice, ka: usize, kz: usize) -> Self::Hist;
    /// Forces and torques of both contacts (pair constants `pa`, `pz`), updating `h`.
    #[allow(clippy::too_many_arguments)]
    fn lanes(
        &self,
        k: &Kin2,
        li: F2,
        lj: F2,
        pa: &PairParams,
        pz: &PairParams,
        h: &mut Self::Hist,
        dt: F2,
    ) -> Out2;
    /// Writes lane `lane` of `h` back as the history of contact `kl` (the step count is the
    /// caller's).
    fn store_lane(&self, c: &mut HistorySlice, kl: usize, h: &Self::Hist, lane: usize);
}

impl<R: LaneRolling> LaneLaw for Kernel<HertzNormal, MindlinTotal, R> {
    type N = HertzNormal;
    type T = MindlinTotal;
    type R = R;
    type Hist = Hist2;

    fn scalar(&self) -> Self {
        *self
    }

    #[inline(always)]
    fn load2(&self, c: &HistorySlice, ka: usize, kz: usize) -> Hist2 {
        Hist2 {
            tangential: V2::new(c.tangential(ka).into(), c.tangential(kz).into()),
            rolling: if R::SPRING {
                V2::new(c.rolling(ka).into(), c.rolling(kz).into())
            } else {
                V2::zero()
            },
        }
    }

    #[inline(always)]
    fn lanes(
        &self,
        k: &Kin2,
        li: F2,
        lj: F2,
        pa: &PairParams,
        pz: &PairParams,
        h: &mut Hist2,
        dt: F2,
    ) -> Out2 {
        self.evaluate2(k, li, lj, &Par2::new(pa, pz), h, dt)
    }

    #[inline(always)]
    fn store_lane(&self, c: &mut HistorySlice, kl: usize, h: &Hist2, lane: usize) {
        c.set_tangential(kl, h.tangential.lane(lane).into());
        if R::SPRING {
            c.set_rolling(kl, h.rolling.lane(lane).into());
        }
    }
}

/// The history fields of the clay's law, for two contacts.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HistClay2 {
    /// Incremental elastic tangential force.
    pub tangential: V2,
    /// Tangential stiffness of the last step.
    pub tangential_stiffness: F2,
    /// Rolling spring torque.
    pub rolling: V2,
    /// Hysteretic δ_max, the largest overlap so far.
    pub delta_max: F2,
    /// Hysteretic δ0, the residual overlap of the unloading line.
    pub delta_0: F2,
}

impl LaneLaw for Kernel<HystereticLinear, MindlinIncremental, ElasticPlasticRolling> {
    type N = HystereticLinear;
    type T = MindlinIncremental;
    type R = ElasticPlasticRolling;
    type Hist = HistClay2;

    fn scalar(&self) -> Self {
        *self
    }

    #[inline(always)]
    fn load2(&self, c: &HistorySlice, ka: usize, kz: usize) -> HistClay2 {
        let (na, nz) = (c.normal(ka), c.normal(kz));
        HistClay2 {
            tangential: V2::new(c.tangential(ka).into(), c.tangential(kz).into()),
            tangential_stiffness: F2::new([c.tangential_stiffness(ka), c.tangential_stiffness(kz)]),
            rolling: V2::new(c.rolling(ka).into(), c.rolling(kz).into()),
            delta_max: F2::new([na[0], nz[0]]),
            delta_0: F2::new([na[1], nz[1]]),
        }
    }

    #[inline(always)]
    fn lanes(
        &self,
        k: &Kin2,
        li: F2,
        lj: F2,
        pa: &PairParams,
        pz: &PairParams,
        h: &mut HistClay2,
        dt: F2,
    ) -> Out2 {
        let two = |f: fn(&PairParams) -> f64| F2::new([f(pa), f(pz)]);
        let HystereticLinear(hy, coh) = self.normal;
        // Hysteretic spring (`HystereticNormal::response`).
        let e = two(|p| p.restitution);
        let k1 = F2::splat(5.0) * k.r_eff * two(|p| p.yield_strength);
        let k2 = k1 / (e * e);
        let delta = k.overlap;
        let dmax = h.delta_max.max(delta);
        let d0 = dmax * (F2::ONE - k1 / k2);
        h.delta_max = dmax;
        h.delta_0 = d0;
        let loading = delta.cmp_ge(dmax);
        let unloading = !loading & delta.cmp_gt(d0);
        let spring = loading.blend(k1 * delta, unloading.blend(k2 * (delta - d0), F2::ZERO));
        let kc = loading.blend(k1, unloading.blend(k2, F2::ZERO));
        let damping = if hy.damping_factor > 0.0 {
            let d = F2::splat(-2.0 * hy.damping_factor) * (k.m_eff * kc).sqrt() * k.vn;
            kc.cmp_gt(F2::ZERO).blend(d, F2::ZERO)
        } else {
            F2::ZERO
        };
        let load = (spring + damping).max(F2::ZERO);
        // Linear cohesion (`LinearCohesion::apply`; the lanes touch, so δ > 0).
        let density = F2::splat(coh.energy_density) * two(|p| p.cohesion_scale);
        let area = F2::splat(coh.area.factor()) * k.r_eff * delta.max(F2::ZERO);
        let fn_ = load - density * area;
        // The shear stiffness (`NormalResponse::shear_stiffness`).
        let st = match hy.stiffness_factor {
            Some(s) => F2::splat(s) * k1,
            None => F2::splat(8.0) * two(|p| p.shear_eff) * (k.r_eff * delta.max(F2::ZERO)).sqrt(),
        };
        // Mindlin, incremental form (`MindlinIncremental::force`).
        let c = F2::splat(-2.0 * (5.0f64 / 6.0).sqrt());
        let gamma = c * two(|p| p.beta) * (st * k.m_eff).sqrt();
        let limit = two(|p| p.friction) * load;
        let fe = h.tangential.tangential_part(k.normal);
        let ts = h.tangential_stiffness;
        let soften = ts.cmp_gt(st) & ts.cmp_gt(F2::ZERO);
        let fe = if soften.any() {
            V2::blend(soften, fe.scale(st / ts), fe)
        } else {
            fe
        };
        h.tangential_stiffness = st;
        let fe = fe.sub(k.vt.scale(st).scale(dt));
        let s2 = fe.norm_squared();
        let slip = s2.cmp_gt(limit * limit);
        let ft = if slip.any() {
            let capped = fe.scale(limit / s2.sqrt());
            h.tangential = V2::blend(slip, capped, fe);
            V2::blend(slip, capped, fe.sub(k.vt.scale(gamma)))
        } else {
            h.tangential = fe;
            fe.sub(k.vt.scale(gamma))
        };
        let rt = self
            .rolling
            .torque2(k, &Par2::new(pa, pz), load, st, &mut h.rolling, dt);
        // The pair loop's sums (`pair_chunk`).
        let arm = k.normal.cross(ft);
        Out2 {
            force: k.normal.scale(fn_).add(ft),
            torque_i: arm.neg().scale(li).add(rt),
            torque_j: arm.neg().scale(lj).sub(rt),
        }
    }

    #[inline(always)]
    fn store_lane(&self, c: &mut HistorySlice, kl: usize, h: &HistClay2, lane: usize) {
        c.set_tangential(kl, h.tangential.lane(lane).into());
        c.set_tangential_stiffness(kl, h.tangential_stiffness.to_array()[lane]);
        c.set_rolling(kl, h.rolling.lane(lane).into());
        c.set_normal(
            kl,
            [h.delta_max.to_array()[lane], h.delta_0.to_array()[lane]],
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{ContactHistory, ContactKinematics, RollingModel};
    use crate::material::{Material, PairCoefficients};
    use crate::Vec3;
    use rand::{Rng, SeedableRng};

    fn v(a: [f64; 3]) -> Vec3 {
        Vec3::new(a[0], a[1], a[2])
    }

    /// Two contacts' kinematics in lanes.
    fn kin2(a: &ContactKinematics, b: &ContactKinematics) -> Kin2 {
        Kin2 {
            normal: V2::new(a.normal.into(), b.normal.into()),
            overlap: F2::new([a.overlap, b.overlap]),
            r_eff: F2::new([a.r_eff, b.r_eff]),
            m_eff: F2::new([a.m_eff, b.m_eff]),
            vn: F2::new([a.vn, b.vn]),
            vt: V2::new(a.vt.into(), b.vt.into()),
            omega_rel: V2::new(a.omega_rel.into(), b.omega_rel.into()),
        }
    }

    /// The pair loop's sums of the scalar force `cf` equal lane `lane` of `out`, bit for bit.
    fn assert_same_sums(
        kin: &ContactKinematics,
        cf: &crate::contact::ContactForce,
        li: f64,
        lj: f64,
        out: &Out2,
        lane: usize,
        case: usize,
    ) {
        let arm = kin.normal.cross(&cf.tangential);
        let f = kin.normal * cf.normal + cf.tangential;
        let ti = -arm * li + cf.rolling_torque;
        let tj = -arm * lj - cf.rolling_torque;
        let bits = |x: Vec3| x.map(f64::to_bits);
        assert_eq!(bits(f), bits(v(out.force.lane(lane))), "force, case {case}");
        assert_eq!(
            bits(ti),
            bits(v(out.torque_i.lane(lane))),
            "torque i, case {case}"
        );
        assert_eq!(
            bits(tj),
            bits(v(out.torque_j.lane(lane))),
            "torque j, case {case}"
        );
    }

    fn check<R: LaneRolling>(k: Kernel<HertzNormal, MindlinTotal, R>, seed: u64) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut m = Material::new("m", 2600.0, 5.2e7, 0.3);
        m.defaults = PairCoefficients {
            restitution: 0.6,
            friction: 0.45,
            rolling_friction: 0.18,
            cohesion_scale: 1.0,
        };
        let p = PairParams::mix(&m, &m, m.defaults);
        let unit = |rng: &mut rand_chacha::ChaCha8Rng| {
            let u = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            u.normalize()
        };
        let (mut slips, mut sticks, mut zero_spin) = (0, 0, 0);
        for case in 0..4000 {
            let one = |rng: &mut rand_chacha::ChaCha8Rng| {
                let n = unit(rng);
                // Scales spanning sticking and sliding contacts, and resting ones (cdt's
                // zero-spin branch).
                let s = 10f64.powf(rng.random_range(-4.0..1.0));
                let spin = if case % 7 == 0 { 0.0 } else { s * 100.0 };
                let kin = ContactKinematics {
                    normal: n,
                    overlap: 1e-4 * rng.random_range(0.01..1.0),
                    r_eff: rng.random_range(0.002..0.003),
                    m_eff: rng.random_range(1e-3..3e-3),
                    vn: rng.random_range(-1.0..1.0) * s,
                    vt: unit(rng) * s,
                    omega_rel: unit(rng) * spin,
                };
                let h = ContactHistory {
                    tangential: unit(rng) * 1e-5 * rng.random_range(0.0..2.0),
                    rolling: unit(rng) * 1e-4 * rng.random_range(0.0..2.0),
                    steps: 3,
                    ..ContactHistory::default()
                };
                let li = 0.005 - 0.5 * kin.overlap;
                (kin, h, li, li + 0.001)
            };
            let a = one(&mut rng);
            let b = one(&mut rng);
            let dt = 3.2e-5;
            let k2 = kin2(&a.0, &b.0);
            let mut h2 = Hist2 {
                tangential: V2::new(a.1.tangential.into(), b.1.tangential.into()),
                rolling: V2::new(a.1.rolling.into(), b.1.rolling.into()),
            };
            let out = k.evaluate2(
                &k2,
                F2::new([a.2, b.2]),
                F2::new([a.3, b.3]),
                &Par2::new(&p, &p),
                &mut h2,
                F2::splat(dt),
            );
            for (lane, (kin, h0, li, lj)) in [a, b].into_iter().enumerate() {
                let mut h = h0;
                let cf = k.evaluate(&kin, &p, &mut h, dt);
                let bits = |x: Vec3| x.map(f64::to_bits);
                assert_same_sums(&kin, &cf, li, lj, &out, lane, case);
                assert_eq!(
                    bits(h.tangential),
                    bits(v(h2.tangential.lane(lane))),
                    "spring"
                );
                if R::SPRING {
                    assert_eq!(bits(h.rolling), bits(v(h2.rolling.lane(lane))), "rolling");
                }
                let spring = cf.tangential.norm();
                if (spring - p.friction * cf.normal.abs()).abs() < 1e-9 * spring {
                    slips += 1;
                } else {
                    sticks += 1;
                }
                if kin.omega_rel == Vec3::zeros() {
                    zero_spin += 1;
                }
            }
        }
        assert!(
            slips > 500 && sticks > 500 && zero_spin > 100,
            "{slips} {sticks} {zero_spin}"
        );
    }

    #[test]
    fn the_clay_lanes_are_bit_identical_to_the_scalar_parts() {
        use crate::contact::{CohesionArea, HystereticNormal, LinearCohesion};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut m = Material::new("clay", 2600.0, 5e7, 0.3);
        m.yield_strength = 2e6;
        let mut p = PairParams::mix(&m, &m, m.defaults);
        (p.friction, p.rolling_friction, p.restitution) = (0.5, 0.2, 0.3);
        let unit = |rng: &mut rand_chacha::ChaCha8Rng| {
            Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize()
        };
        // Branch counts over all cases: loading, unloading, below δ0, softening, sliding.
        let mut seen = [0usize; 5];
        for (stiffness_factor, damping_factor) in [(Some(0.4), 0.5), (None, 0.0), (None, 0.5)] {
            let law = Kernel::new(
                HystereticLinear(
                    HystereticNormal {
                        stiffness_factor,
                        damping_factor,
                    },
                    LinearCohesion {
                        energy_density: 3e5,
                        area: CohesionArea::V2,
                    },
                ),
                MindlinIncremental,
                ElasticPlasticRolling {},
            );
            for case in 0..3000 {
                let one = |rng: &mut rand_chacha::ChaCha8Rng| {
                    let s = 10f64.powf(rng.random_range(-4.0..0.5));
                    let overlap = 1e-3 * rng.random_range(0.01..1.0);
                    // δ_max below, at or above δ, so all three branches come up.
                    let dmax = overlap * [0.5, 1.0, 1.05, 1.5, 3.0][case % 5];
                    let kin = ContactKinematics {
                        normal: unit(rng),
                        overlap,
                        r_eff: rng.random_range(0.008..0.012),
                        m_eff: rng.random_range(0.02..0.05),
                        vn: rng.random_range(-1.0..1.0) * s,
                        vt: unit(rng) * s,
                        omega_rel: unit(rng) * s * 50.0,
                    };
                    let h = ContactHistory {
                        tangential: unit(rng) * rng.random_range(0.0..200.0),
                        tangential_stiffness: rng.random_range(0.0..2e6),
                        rolling: unit(rng) * rng.random_range(0.0..2.0),
                        normal: [dmax, dmax * (1.0 - p.restitution * p.restitution)],
                        steps: 3,
                    };
                    let li = 0.02 - 0.5 * overlap;
                    (kin, h, li, li + 0.002)
                };
                let (a, b) = (one(&mut rng), one(&mut rng));
                let dt = 1e-4;
                let k2 = kin2(&a.0, &b.0);
                let mut h2 = HistClay2 {
                    tangential: V2::new(a.1.tangential.into(), b.1.tangential.into()),
                    tangential_stiffness: F2::new([
                        a.1.tangential_stiffness,
                        b.1.tangential_stiffness,
                    ]),
                    rolling: V2::new(a.1.rolling.into(), b.1.rolling.into()),
                    delta_max: F2::new([a.1.normal[0], b.1.normal[0]]),
                    delta_0: F2::new([a.1.normal[1], b.1.normal[1]]),
                };
                let out = law.lanes(
                    &k2,
                    F2::new([a.2, b.2]),
                    F2::new([a.3, b.3]),
                    &p,
                    &p,
                    &mut h2,
                    F2::splat(dt),
                );
                for (lane, (kin, h0, li, lj)) in [a, b].into_iter().enumerate() {
                    let mut h = h0;
                    let cf = law.evaluate(&kin, &p, &mut h, dt);
                    let bits = |x: Vec3| x.map(f64::to_bits);
                    assert_same_sums(&kin, &cf, li, lj, &out, lane, case);
                    let at = |x: F2| x.to_array()[lane].to_bits();
                    assert_eq!(bits(h.tangential), bits(v(h2.tangential.lane(lane))));
                    assert_eq!(
                        h.tangential_stiffness.to_bits(),
                        at(h2.tangential_stiffness)
                    );
                    assert_eq!(bits(h.rolling), bits(v(h2.rolling.lane(lane))));
                    assert_eq!(h.normal[0].to_bits(), at(h2.delta_max), "δ_max");
                    assert_eq!(h.normal[1].to_bits(), at(h2.delta_0), "δ0");
                    let (dmax, d0) = (h0.normal[0], h0.normal[0] * (1.0 - 0.09));
                    seen[0] += (kin.overlap >= dmax) as usize;
                    seen[1] += (kin.overlap < dmax && kin.overlap > d0) as usize;
                    seen[2] += (kin.overlap <= d0) as usize;
                    seen[3] += (h0.tangential_stiffness > h.tangential_stiffness) as usize;
                    // Sliding: the tangential force at μ times the repulsive load.
                    let cohesion = 3e5 * CohesionArea::V2.area(kin.overlap, kin.r_eff);
                    let load = cf.normal + cohesion;
                    let slid = (cf.tangential.norm() - p.friction * load).abs();
                    seen[4] += (load > 0.0 && slid < 1e-9 * cf.tangential.norm()) as usize;
                }
            }
        }
        assert!(seen.iter().all(|&n| n > 300), "branches seen: {seen:?}");
    }

    #[test]
    fn two_lane_kernels_are_bit_identical_to_the_scalar_parts() {
        fn law<R: LaneRolling>(clipped: bool, r: R) -> Kernel<HertzNormal, MindlinTotal, R> {
            Kernel::new(HertzNormal { clipped }, MindlinTotal, r)
        }
        for clipped in [false, true] {
            check(law(clipped, NoRolling), 1);
            check(law(clipped, ConstantTorqueRolling {}), 2);
            check(law(clipped, ElasticPlasticRolling {}), 3);
        }
        // The enum names map to these parts.
        assert!(matches!(
            RollingModel::from_name("epsd2"),
            Some(RollingModel::ElasticPlastic(_))
        ));
    }
}
