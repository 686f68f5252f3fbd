//! Several contacts at a time: the Hertz–Mindlin laws of the benchmark (Hertz normal part,
//! Mindlin total form, no/cdt/epsd2 rolling) and the clay's law (hysteretic spring with
//! linear cohesion, Mindlin incremental form, epsd2 rolling) evaluated on contacts in SIMD
//! lanes: two (`wide::f64x2`: SSE2 on x86-64, plain arrays elsewhere), or four ([`F4`], AVX)
//! where the CPU has AVX2.
//!
//! A contact loop is latency-bound: each contact is a chain of square roots and divisions.
//! N contacts per instruction divide the arithmetic by N and run N chains side by side. Every
//! lane performs exactly the floating-point operations of the scalar parts, in the same order
//! (branches become blends of both outcomes), so the results are bit-identical to the scalar
//! kernel, whatever the lane count: `tests` checks it on random contacts covering every
//! branch, for both lane types.

use super::{
    ConstantTorqueRolling, ElasticPlasticRolling, HertzNormal, Kernel, NoRolling, RollingSide,
};
use super::{HistorySlice, HystereticLinear, MindlinIncremental, MindlinTotal};
use super::{NormalSide, TangentialSide};
use crate::material::PairParams;
use std::ops::{Add, BitAnd, BitXor, Div, Mul, Not, Sub};
use wide::{f64x2, CmpGe, CmpGt, CmpLe, CmpLt};

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::F4;

/// The most lanes of any [`Lane`] type.
pub(crate) const MAX_LANES: usize = 4;

/// N f64 lanes with IEEE operations per lane. Comparisons return masks (all bits set or
/// clear per lane) of the same type. Every implementation gives, lane for lane, the bits of
/// `wide::f64x2` on SSE2, which are those of the scalar operations.
pub(crate) trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + BitAnd<Output = Self>
    + BitXor<Output = Self>
    + Not<Output = Self>
{
    /// Lane count (at most [`MAX_LANES`]).
    const N: usize;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// Lane `l` is `f(l)`, called for l = 0, 1, … in order.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// The first N values of `x` (which must have as many).
    fn load(x: &[f64]) -> Self;
    /// Lane `l`.
    fn lane(self, l: usize) -> f64;
    /// Square root.
    fn sqrt(self) -> Self;
    /// |x| (the sign bit cleared).
    fn abs(self) -> Self;
    /// The larger, and `self` where `o` is NaN (`wide`'s `max`).
    fn max(self, o: Self) -> Self;
    /// `self > o` (false for NaN).
    fn cmp_gt(self, o: Self) -> Self;
    /// `self >= o`.
    fn cmp_ge(self, o: Self) -> Self;
    /// `self < o`.
    fn cmp_lt(self, o: Self) -> Self;
    /// `self <= o`.
    fn cmp_le(self, o: Self) -> Self;
    /// Per lane of this mask: `t` where set, else `f`.
    fn blend(self, t: Self, f: Self) -> Self;
    /// Bit l set where lane l of this mask is set.
    fn move_mask(self) -> u32;
    /// Some lane of this mask is set.
    #[inline(always)]
    fn any(self) -> bool {
        self.move_mask() != 0
    }
    /// Every lane of this mask is set.
    #[inline(always)]
    fn all(self) -> bool {
        self.move_mask() == (1 << Self::N) - 1
    }
    /// 0 in every lane.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
}

/// Lane methods that are `wide`'s own (its SSE2 forms are the reference bits).
macro_rules! wide_ops {
    ($($f:ident($($a:ident),*) = $op:path;)*) => {
        $(
            #[inline(always)]
            fn $f(self $(, $a: Self)*) -> Self {
                $op(self $(, $a)*)
            }
        )*
    };
}

impl Lane for f64x2 {
    const N: usize = 2;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        f64x2::splat(x)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let a = f(0);
        f64x2::new([a, f(1)])
    }
    #[inline(always)]
    fn load(x: &[f64]) -> Self {
        f64x2::new([x[0], x[1]])
    }
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        self.to_array()[l]
    }
    wide_ops! {
        sqrt() = f64x2::sqrt;
        abs() = f64x2::abs;
        max(o) = f64x2::max;
        cmp_gt(o) = CmpGt::cmp_gt;
        cmp_ge(o) = CmpGe::cmp_ge;
        cmp_lt(o) = CmpLt::cmp_lt;
        cmp_le(o) = CmpLe::cmp_le;
        blend(t, f) = f64x2::blend;
    }
    #[inline(always)]
    fn move_mask(self) -> u32 {
        f64x2::move_mask(self) as u32
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    //! Four lanes in one AVX register. `wide` fixes its register width when it is compiled,
    //! so the four-lane kernel, which is chosen at run time, has its own type.
    use super::Lane;
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitXor, Div, Mul, Not, Sub};

    /// Four f64 lanes (AVX). Only code that has checked that the CPU has AVX2 may make one:
    /// the pair loop's AVX2 copy (`simulation::pair_chunk_lanes`) and the tests, which check
    /// first. Every operation is the 256-bit form of the SSE2 one `wide::f64x2` uses.
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub(crate) struct F4(__m256d);

    // SAFETY, for every `unsafe` block below: AVX intrinsics on register values, sound on a
    // CPU with AVX, which the makers of an F4 have checked (see `F4`).
    macro_rules! binary {
        ($tr:ident, $f:ident, $op:ident) => {
            impl $tr for F4 {
                type Output = F4;
                #[inline(always)]
                fn $f(self, o: F4) -> F4 {
                    F4(unsafe { $op(self.0, o.0) })
                }
            }
        };
    }
    binary!(Add, add, _mm256_add_pd);
    binary!(Sub, sub, _mm256_sub_pd);
    binary!(Mul, mul, _mm256_mul_pd);
    binary!(Div, div, _mm256_div_pd);
    binary!(BitAnd, bitand, _mm256_and_pd);
    binary!(BitXor, bitxor, _mm256_xor_pd);

    /// A comparison: ordered (false where either is NaN), as SSE2's; quiet, which only
    /// changes the exception flags.
    macro_rules! compare {
        ($f:ident, $pred:ident) => {
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                F4(unsafe { _mm256_cmp_pd::<$pred>(self.0, o.0) })
            }
        };
    }

    impl Not for F4 {
        type Output = F4;
        #[inline(always)]
        fn not(self) -> F4 {
            self ^ F4::splat(f64::from_bits(u64::MAX))
        }
    }

    impl Lane for F4 {
        const N: usize = 4;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            F4(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
            let (a, b, c) = (f(0), f(1), f(2));
            F4(unsafe { _mm256_setr_pd(a, b, c, f(3)) })
        }
        #[inline(always)]
        fn load(x: &[f64]) -> Self {
            let x = &x[..4];
            F4(unsafe { _mm256_loadu_pd(x.as_ptr()) })
        }
        #[inline(always)]
        fn lane(self, l: usize) -> f64 {
            let a: [f64; 4] = unsafe { std::mem::transmute(self.0) };
            a[l]
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            F4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> Self {
            self & F4::splat(f64::from_bits(i64::MAX as u64))
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // As `wide`: maxpd gives `o` where either is NaN, so lanes where `o` is NaN
            // take `self`.
            unsafe {
                let m = _mm256_max_pd(self.0, o.0);
                F4(_mm256_blendv_pd(
                    m,
                    self.0,
                    _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0),
                ))
            }
        }
        compare!(cmp_gt, _CMP_GT_OQ);
        compare!(cmp_ge, _CMP_GE_OQ);
        compare!(cmp_lt, _CMP_LT_OQ);
        compare!(cmp_le, _CMP_LE_OQ);
        #[inline(always)]
        fn blend(self, t: Self, f: Self) -> Self {
            // Masks are all bits set or clear per lane, so the sign-bit blend equals
            // `wide`'s bitwise one.
            F4(unsafe { _mm256_blendv_pd(f.0, t.0, self.0) })
        }
        #[inline(always)]
        fn move_mask(self) -> u32 {
            (unsafe { _mm256_movemask_pd(self.0) }) as u32
        }
    }
}

/// −x, flipping the sign bit like scalar negation (`wide`'s `-x` is `0 − x`, which differs
/// for ±0).
#[inline(always)]
fn neg<F: Lane>(x: F) -> F {
    x ^ F::splat(-0.0)
}

/// A 3-vector per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct V3<F> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F: Lane> V3<F> {
    /// Lane `l` is `f(l)`, called once per lane.
    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> [f64; 3]) -> Self {
        let mut a = [[0.0; 3]; MAX_LANES];
        for (l, al) in a.iter_mut().enumerate().take(F::N) {
            *al = f(l);
        }
        V3 {
            x: F::from_fn(|l| a[l][0]),
            y: F::from_fn(|l| a[l][1]),
            z: F::from_fn(|l| a[l][2]),
        }
    }

    /// Zero in every lane.
    #[inline(always)]
    pub fn zero() -> Self {
        V3 {
            x: F::zero(),
            y: F::zero(),
            z: F::zero(),
        }
    }

    /// Lane `l`.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> [f64; 3] {
        [self.x.lane(l), self.y.lane(l), self.z.lane(l)]
    }

    #[inline(always)]
    pub(crate) fn dot(self, o: Self) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    fn norm_squared(self) -> F {
        self.dot(self)
    }

    /// `v − n (v·n)`, as `contact::tangential_part`.
    #[inline(always)]
    fn tangential_part(self, n: Self) -> Self {
        let d = self.dot(n);
        V3 {
            x: self.x - n.x * d,
            y: self.y - n.y * d,
            z: self.z - n.z * d,
        }
    }

    #[inline(always)]
    pub(crate) fn scale(self, s: F) -> Self {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    #[inline(always)]
    pub(crate) fn add(self, o: Self) -> Self {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    pub(crate) fn sub(self, o: Self) -> Self {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    #[inline(always)]
    fn neg(self) -> Self {
        V3 {
            x: neg(self.x),
            y: neg(self.y),
            z: neg(self.z),
        }
    }

    /// `self × b`, nalgebra's formula.
    #[inline(always)]
    pub(crate) fn cross(self, b: Self) -> Self {
        V3 {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }

    /// Per lane: `t` where `mask` is set, else `f`.
    #[inline(always)]
    fn blend(mask: F, t: Self, f: Self) -> Self {
        V3 {
            x: mask.blend(t.x, f.x),
            y: mask.blend(t.y, f.y),
            z: mask.blend(t.z, f.z),
        }
    }
}

/// Kinematics of N contacts (see [`super::ContactKinematics`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Kin<F> {
    pub normal: V3<F>,
    pub overlap: F,
    pub r_eff: F,
    pub m_eff: F,
    pub vn: F,
    pub vt: V3<F>,
    pub omega_rel: V3<F>,
}

/// The pair constants the lane laws use, per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Par<F> {
    pub youngs_eff: F,
    pub shear_eff: F,
    pub beta: F,
    pub friction: F,
    pub rolling_friction: F,
}

impl<F: Lane> Par<F> {
    /// From the contacts' pair constants, lane by lane.
    #[inline(always)]
    pub fn new(p: &[&PairParams; MAX_LANES]) -> Self {
        Par {
            youngs_eff: F::from_fn(|l| p[l].youngs_eff),
            shear_eff: F::from_fn(|l| p[l].shear_eff),
            beta: F::from_fn(|l| p[l].beta),
            friction: F::from_fn(|l| p[l].friction),
            rolling_friction: F::from_fn(|l| p[l].rolling_friction),
        }
    }
}

/// The history fields the Hertz–Mindlin lane laws use.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HistMindlin<F> {
    pub tangential: V3<F>,
    pub rolling: V3<F>,
}

/// What N contacts produce: force on i, torque on i, torque on j (the force on j is −f).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Out<F> {
    pub force: V3<F>,
    pub torque_i: V3<F>,
    pub torque_j: V3<F>,
}

/// A rolling part with a lane version.
pub(crate) trait LaneRolling: RollingSide {
    /// As [`RollingSide::torque`], for N contacts; `load` and `st` come from the normal
    /// and tangential parts.
    fn torque_lanes<F: Lane>(
        &self,
        k: &Kin<F>,
        p: &Par<F>,
        load: F,
        st: F,
        h: &mut V3<F>,
        dt: F,
    ) -> V3<F>;
}

impl LaneRolling for NoRolling {
    #[inline(always)]
    fn torque_lanes<F: Lane>(
        &self,
        _: &Kin<F>,
        _: &Par<F>,
        _: F,
        _: F,
        _: &mut V3<F>,
        _: F,
    ) -> V3<F> {
        V3::zero()
    }
}

impl LaneRolling for ConstantTorqueRolling {
    #[inline(always)]
    fn torque_lanes<F: Lane>(
        &self,
        k: &Kin<F>,
        p: &Par<F>,
        load: F,
        _: F,
        _: &mut V3<F>,
        _: F,
    ) -> V3<F> {
        let w = k.omega_rel.tangential_part(k.normal);
        let wn = w.norm_squared().sqrt();
        let t = w.neg().scale(p.rolling_friction * k.r_eff * load / wn);
        V3::blend(wn.cmp_le(F::splat(1e-300)), V3::zero(), t)
    }
}

impl LaneRolling for ElasticPlasticRolling {
    #[inline(always)]
    fn torque_lanes<F: Lane>(
        &self,
        k: &Kin<F>,
        p: &Par<F>,
        load: F,
        st: F,
        h: &mut V3<F>,
        dt: F,
    ) -> V3<F> {
        let kr = st * k.r_eff * k.r_eff;
        let w = k.omega_rel.tangential_part(k.normal);
        let m = h.tangential_part(k.normal).add(w.scale(kr * dt));
        let limit = p.rolling_friction * k.r_eff * load;
        let m2 = m.norm_squared();
        let cap = m2.cmp_gt(limit * limit);
        // The cap (a square root and a division) only where a lane exceeds it.
        let m = if cap.any() {
            V3::blend(cap, m.scale(limit / m2.sqrt()), m)
        } else {
            m
        };
        *h = m;
        m.neg()
    }
}

impl<R: LaneRolling> Kernel<HertzNormal, MindlinTotal, R> {
    /// As [`Kernel::evaluate`] followed by the pair loop's force and torque sums, for N
    /// contacts (the last lanes may repeat an earlier one), updating `h`. The history steps
    /// are the caller's to count.
    #[inline(always)]
    pub fn evaluate_lanes<F: Lane>(
        &self,
        k: &Kin<F>,
        li: F,
        lj: F,
        p: &Par<F>,
        h: &mut HistMindlin<F>,
        dt: F,
    ) -> Out<F> {
        let c = F::splat(-2.0 * (5.0f64 / 6.0).sqrt());
        // Hertz (`HertzNormal::response`).
        let a = (k.r_eff * k.overlap).sqrt();
        let sn = F::splat(2.0) * p.youngs_eff * a;
        let kn = F::splat(2.0 / 3.0) * sn;
        let gamma = c * p.beta * (sn * k.m_eff).sqrt();
        let mut fn_ = kn * k.overlap - gamma * k.vn;
        if self.normal.clipped {
            fn_ = fn_.cmp_lt(F::zero()).blend(F::zero(), fn_);
        }
        let load = fn_.abs();
        // Mindlin, total form (`MindlinTotal::force`).
        let st = F::splat(8.0) * p.shear_eff * a;
        let limit = p.friction * load;
        let xi = h.tangential.tangential_part(k.normal).add(k.vt.scale(dt));
        let spring = xi.scale(neg(st));
        let s2 = spring.norm_squared();
        let slip = s2.cmp_gt(limit * limit);
        // The sticking force (its damping needs a square root) unless every lane slides.
        let ft_stick = if slip.all() {
            V3::zero()
        } else {
            let gamma_t = c * p.beta * (st * k.m_eff).sqrt();
            spring.sub(k.vt.scale(gamma_t))
        };
        // The sliding branch (a square root and four divisions) only where a lane slides:
        // the blends below pick the sticking values in every lane otherwise.
        let ft = if slip.any() {
            let ft_slip = spring.scale(limit / s2.sqrt());
            let xi_slip = V3::blend(
                st.cmp_gt(F::zero()),
                V3 {
                    x: neg(ft_slip.x) / st,
                    y: neg(ft_slip.y) / st,
                    z: neg(ft_slip.z) / st,
                },
                V3::zero(),
            );
            h.tangential = V3::blend(slip, xi_slip, xi);
            V3::blend(slip, ft_slip, ft_stick)
        } else {
            h.tangential = xi;
            ft_stick
        };
        let rt = self
            .rolling
            .torque_lanes(k, p, load, st, &mut h.rolling, dt);
        // The pair loop's sums (`pair_chunk`).
        let arm = k.normal.cross(ft);
        let force = k.normal.scale(fn_).add(ft);
        Out {
            force,
            torque_i: arm.neg().scale(li).add(rt),
            torque_j: arm.neg().scale(lj).sub(rt),
        }
    }
}

/// A law with a form on N contacts at a time, for the batched pair loop: how it reads and
/// writes the history columns of N contacts, and its forces for all. Every lane performs
/// the operations of the scalar kernel ([`LaneLaw::scalar`]) in its order, so the same bits.
pub(crate) trait LaneLaw: Copy + Sync {
    /// Normal part of the scalar kernel.
    type N: NormalSide;
    /// Tangential part of the scalar kernel.
    type T: TangentialSide;
    /// Rolling part of the scalar kernel.
    type R: RollingSide;
    /// The history fields the law uses, for N contacts.
    type Hist<F: Lane>: Copy;
    /// The same law as a scalar kernel (for loops without a lane form).
    fn scalar(&self) -> Kernel<Self::N, Self::T, Self::R>;
    /// The histories of contacts `ks[0..F::N]`.
    fn load<F: Lane>(&self, c: &HistorySlice, ks: &[usize; MAX_LANES]) -> Self::Hist<F>;
    /// Forces and torques of the contacts (pair constants `p[l]` in lane l), updating `h`.
    fn lanes<F: Lane>(
        &self,
        k: &Kin<F>,
        li: F,
        lj: F,
        p: &[&PairParams; MAX_LANES],
        h: &mut Self::Hist<F>,
        dt: F,
    ) -> Out<F>;
    /// Writes lane `lane` of `h` back as the history of contact `kl` (the step count is the
    /// caller's).
    fn store_lane<F: Lane>(&self, c: &mut HistorySlice, kl: usize, h: &Self::Hist<F>, lane: usize);
}

impl<R: LaneRolling> LaneLaw for Kernel<HertzNormal, MindlinTotal, R> {
    type N = HertzNormal;
    type T = MindlinTotal;
    type R = R;
    type Hist<F: Lane> = HistMindlin<F>;

    fn scalar(&self) -> Self {
        *self
    }

    #[inline(always)]
    fn load<F: Lane>(&self, c: &HistorySlice, ks: &[usize; MAX_LANES]) -> HistMindlin<F> {
        HistMindlin {
            tangential: V3::from_fn(|l| c.tangential(ks[l]).into()),
            rolling: if R::SPRING {
                V3::from_fn(|l| c.rolling(ks[l]).into())
            } else {
                V3::zero()
            },
        }
    }

    #[inline(always)]
    fn lanes<F: Lane>(
        &self,
        k: &Kin<F>,
        li: F,
        lj: F,
        p: &[&PairParams; MAX_LANES],
        h: &mut HistMindlin<F>,
        dt: F,
    ) -> Out<F> {
        self.evaluate_lanes(k, li, lj, &Par::new(p), h, dt)
    }

    #[inline(always)]
    fn store_lane<F: Lane>(
        &self,
        c: &mut HistorySlice,
        kl: usize,
        h: &HistMindlin<F>,
        lane: usize,
    ) {
        c.set_tangential(kl, h.tangential.lane(lane).into());
        if R::SPRING {
            c.set_rolling(kl, h.rolling.lane(lane).into());
        }
    }
}

/// The history fields of the clay's law, for N contacts.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HistClay<F> {
    /// Incremental elastic tangential force.
    pub tangential: V3<F>,
    /// Tangential stiffness of the last step.
    pub tangential_stiffness: F,
    /// Rolling spring torque.
    pub rolling: V3<F>,
    /// Hysteretic δ_max, the largest overlap so far.
    pub delta_max: F,
    /// Hysteretic δ0, the residual overlap of the unloading line.
    pub delta_0: F,
}

impl LaneLaw for Kernel<HystereticLinear, MindlinIncremental, ElasticPlasticRolling> {
    type N = HystereticLinear;
    type T = MindlinIncremental;
    type R = ElasticPlasticRolling;
    type Hist<F: Lane> = HistClay<F>;

    fn scalar(&self) -> Self {
        *self
    }

    #[inline(always)]
    fn load<F: Lane>(&self, c: &HistorySlice, ks: &[usize; MAX_LANES]) -> HistClay<F> {
        HistClay {
            tangential: V3::from_fn(|l| c.tangential(ks[l]).into()),
            tangential_stiffness: F::from_fn(|l| c.tangential_stiffness(ks[l])),
            rolling: V3::from_fn(|l| c.rolling(ks[l]).into()),
            delta_max: F::from_fn(|l| c.normal(ks[l])[0]),
            delta_0: F::from_fn(|l| c.normal(ks[l])[1]),
        }
    }

    #[inline(always)]
    fn lanes<F: Lane>(
        &self,
        k: &Kin<F>,
        li: F,
        lj: F,
        p: &[&PairParams; MAX_LANES],
        h: &mut HistClay<F>,
        dt: F,
    ) -> Out<F> {
        // The constants the Hertz–Mindlin lanes share, built once; the clay's own beside them.
        let par = Par::new(p);
        let each = |f: fn(&PairParams) -> f64| F::from_fn(|l| f(p[l]));
        let HystereticLinear(hy, coh) = self.normal;
        // Hysteretic spring (`HystereticNormal::response`).
        let e = each(|p| p.restitution);
        let k1 = F::splat(5.0) * k.r_eff * each(|p| p.yield_strength);
        let k2 = k1 / (e * e);
        let delta = k.overlap;
        let dmax = h.delta_max.max(delta);
        let d0 = dmax * (F::splat(1.0) - k1 / k2);
        h.delta_max = dmax;
        h.delta_0 = d0;
        let loading = delta.cmp_ge(dmax);
        let unloading = !loading & delta.cmp_gt(d0);
        let spring = loading.blend(k1 * delta, unloading.blend(k2 * (delta - d0), F::zero()));
        let kc = loading.blend(k1, unloading.blend(k2, F::zero()));
        let damping = if hy.damping_factor > 0.0 {
            let d = F::splat(-2.0 * hy.damping_factor) * (k.m_eff * kc).sqrt() * k.vn;
            kc.cmp_gt(F::zero()).blend(d, F::zero())
        } else {
            F::zero()
        };
        let load = (spring + damping).max(F::zero());
        // Linear cohesion (`LinearCohesion::apply`; the lanes touch, so δ > 0).
        let density = F::splat(coh.energy_density) * each(|p| p.cohesion_scale);
        let area = F::splat(coh.area.factor()) * k.r_eff * delta.max(F::zero());
        let fn_ = load - density * area;
        // The shear stiffness (`NormalResponse::shear_stiffness`).
        let st = match hy.stiffness_factor {
            Some(s) => F::splat(s) * k1,
            None => F::splat(8.0) * par.shear_eff * (k.r_eff * delta.max(F::zero())).sqrt(),
        };
        // Mindlin, incremental form (`MindlinIncremental::force`).
        let c = F::splat(-2.0 * (5.0f64 / 6.0).sqrt());
        let gamma = c * par.beta * (st * k.m_eff).sqrt();
        let limit = par.friction * load;
        let fe = h.tangential.tangential_part(k.normal);
        let ts = h.tangential_stiffness;
        let soften = ts.cmp_gt(st) & ts.cmp_gt(F::zero());
        let fe = if soften.any() {
            V3::blend(soften, fe.scale(st / ts), fe)
        } else {
            fe
        };
        h.tangential_stiffness = st;
        let fe = fe.sub(k.vt.scale(st).scale(dt));
        let s2 = fe.norm_squared();
        let slip = s2.cmp_gt(limit * limit);
        let ft = if slip.any() {
            let capped = fe.scale(limit / s2.sqrt());
            h.tangential = V3::blend(slip, capped, fe);
            V3::blend(slip, capped, fe.sub(k.vt.scale(gamma)))
        } else {
            h.tangential = fe;
            fe.sub(k.vt.scale(gamma))
        };
        let rt = self
            .rolling
            .torque_lanes(k, &par, load, st, &mut h.rolling, dt);
        // The pair loop's sums (`pair_chunk`).
        let arm = k.normal.cross(ft);
        Out {
            force: k.normal.scale(fn_).add(ft),
            torque_i: arm.neg().scale(li).add(rt),
            torque_j: arm.neg().scale(lj).sub(rt),
        }
    }

    #[inline(always)]
    fn store_lane<F: Lane>(&self, c: &mut HistorySlice, kl: usize, h: &HistClay<F>, lane: usize) {
        c.set_tangential(kl, h.tangential.lane(lane).into());
        c.set_tangential_stiffness(kl, h.tangential_stiffness.lane(lane));
        c.set_rolling(kl, h.rolling.lane(lane).into());
        c.set_normal(kl, [h.delta_max.lane(lane), h.delta_0.lane(lane)]);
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

    /// N contacts' kinematics in lanes.
    fn kin_lanes<F: Lane>(k: &[ContactKinematics]) -> Kin<F> {
        Kin {
            normal: V3::from_fn(|l| k[l].normal.into()),
            overlap: F::from_fn(|l| k[l].overlap),
            r_eff: F::from_fn(|l| k[l].r_eff),
            m_eff: F::from_fn(|l| k[l].m_eff),
            vn: F::from_fn(|l| k[l].vn),
            vt: V3::from_fn(|l| k[l].vt.into()),
            omega_rel: V3::from_fn(|l| k[l].omega_rel.into()),
        }
    }

    /// The pair loop's sums of the scalar force `cf` equal lane `lane` of `out`, bit for bit.
    fn assert_same_sums<F: Lane>(
        kin: &ContactKinematics,
        cf: &crate::contact::ContactForce,
        li: f64,
        lj: f64,
        out: &Out<F>,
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

    /// Random Hertz–Mindlin contacts, N per call of the lane kernel: lane l must give the
    /// scalar kernel's bits for contact l.
    fn check<F: Lane, R: LaneRolling>(k: Kernel<HertzNormal, MindlinTotal, R>, seed: u64) {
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
        for case in 0..8000 / F::N {
            let one = |rng: &mut rand_chacha::ChaCha8Rng, l: usize| {
                let n = unit(rng);
                // Scales spanning sticking and sliding contacts, and resting ones (cdt's
                // zero-spin branch).
                let s = 10f64.powf(rng.random_range(-4.0..1.0));
                let spin = if (case * F::N + l).is_multiple_of(7) {
                    0.0
                } else {
                    s * 100.0
                };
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
            let cs: Vec<_> = (0..F::N).map(|l| one(&mut rng, l)).collect();
            let dt = 3.2e-5;
            let kins: Vec<_> = cs.iter().map(|c| c.0).collect();
            let mut hl = HistMindlin {
                tangential: V3::from_fn(|l| cs[l].1.tangential.into()),
                rolling: V3::from_fn(|l| cs[l].1.rolling.into()),
            };
            let out = k.evaluate_lanes(
                &kin_lanes::<F>(&kins),
                F::from_fn(|l| cs[l].2),
                F::from_fn(|l| cs[l].3),
                &Par::new(&[&p; MAX_LANES]),
                &mut hl,
                F::splat(dt),
            );
            for (lane, &(kin, h0, li, lj)) in cs.iter().enumerate() {
                let mut h = h0;
                let cf = k.evaluate(&kin, &p, &mut h, dt);
                let bits = |x: Vec3| x.map(f64::to_bits);
                assert_same_sums(&kin, &cf, li, lj, &out, lane, case);
                assert_eq!(
                    bits(h.tangential),
                    bits(v(hl.tangential.lane(lane))),
                    "spring"
                );
                if R::SPRING {
                    assert_eq!(bits(h.rolling), bits(v(hl.rolling.lane(lane))), "rolling");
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

    fn check_clay<F: Lane>() {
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
            for case in 0..6000 / F::N {
                let one = |rng: &mut rand_chacha::ChaCha8Rng, l: usize| {
                    let s = 10f64.powf(rng.random_range(-4.0..0.5));
                    let overlap = 1e-3 * rng.random_range(0.01..1.0);
                    // δ_max below, at or above δ, so all three branches come up.
                    let dmax = overlap * [0.5, 1.0, 1.05, 1.5, 3.0][(case * F::N + l) % 5];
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
                let cs: Vec<_> = (0..F::N).map(|l| one(&mut rng, l)).collect();
                let dt = 1e-4;
                let kins: Vec<_> = cs.iter().map(|c| c.0).collect();
                let mut hl = HistClay {
                    tangential: V3::from_fn(|l| cs[l].1.tangential.into()),
                    tangential_stiffness: F::from_fn(|l| cs[l].1.tangential_stiffness),
                    rolling: V3::from_fn(|l| cs[l].1.rolling.into()),
                    delta_max: F::from_fn(|l| cs[l].1.normal[0]),
                    delta_0: F::from_fn(|l| cs[l].1.normal[1]),
                };
                let out = law.lanes(
                    &kin_lanes::<F>(&kins),
                    F::from_fn(|l| cs[l].2),
                    F::from_fn(|l| cs[l].3),
                    &[&p; MAX_LANES],
                    &mut hl,
                    F::splat(dt),
                );
                for (lane, &(kin, h0, li, lj)) in cs.iter().enumerate() {
                    let mut h = h0;
                    let cf = law.evaluate(&kin, &p, &mut h, dt);
                    let bits = |x: Vec3| x.map(f64::to_bits);
                    assert_same_sums(&kin, &cf, li, lj, &out, lane, case);
                    let at = |x: F| x.lane(lane).to_bits();
                    assert_eq!(bits(h.tangential), bits(v(hl.tangential.lane(lane))));
                    assert_eq!(
                        h.tangential_stiffness.to_bits(),
                        at(hl.tangential_stiffness)
                    );
                    assert_eq!(bits(h.rolling), bits(v(hl.rolling.lane(lane))));
                    assert_eq!(h.normal[0].to_bits(), at(hl.delta_max), "δ_max");
                    assert_eq!(h.normal[1].to_bits(), at(hl.delta_0), "δ0");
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

    fn check_hertz_mindlin<F: Lane>() {
        fn law<R: LaneRolling>(clipped: bool, r: R) -> Kernel<HertzNormal, MindlinTotal, R> {
            Kernel::new(HertzNormal { clipped }, MindlinTotal, r)
        }
        for clipped in [false, true] {
            check::<F, _>(law(clipped, NoRolling), 1);
            check::<F, _>(law(clipped, ConstantTorqueRolling {}), 2);
            check::<F, _>(law(clipped, ElasticPlasticRolling {}), 3);
        }
    }

    /// Whether the four-lane type can run here (it needs AVX2, as the pair loop checks).
    #[cfg(target_arch = "x86_64")]
    fn four_lanes_run_here() -> bool {
        let yes = std::arch::is_x86_feature_detected!("avx2");
        if !yes {
            eprintln!("no AVX2 on this CPU: the four-lane kernels are not checked");
        }
        yes
    }

    #[test]
    fn the_clay_lanes_are_bit_identical_to_the_scalar_parts() {
        check_clay::<f64x2>();
        #[cfg(target_arch = "x86_64")]
        if four_lanes_run_here() {
            check_clay::<F4>();
        }
    }

    #[test]
    fn lane_kernels_are_bit_identical_to_the_scalar_parts() {
        check_hertz_mindlin::<f64x2>();
        #[cfg(target_arch = "x86_64")]
        if four_lanes_run_here() {
            check_hertz_mindlin::<F4>();
        }
        // The enum names map to these parts.
        assert!(matches!(
            RollingModel::from_name("epsd2"),
            Some(RollingModel::ElasticPlastic(_))
        ));
    }

    #[test]
    fn lane_types_agree_with_scalar_ops_on_edge_values() {
        // NaN, ±0, infinities and subnormals through max, the comparisons, blends, abs and
        // negation: where SIMD forms can differ from scalar code.
        let xs = [
            0.0,
            -0.0,
            1.5,
            -2.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-310,
        ];
        let m = |c: bool| if c { u64::MAX } else { 0 };
        let max = |p: f64, q: f64| if q.is_nan() || p > q { p } else { q };
        // Per (a, b): the scalar results of the ops `ops` applies, lane by lane.
        let scalar = |a: f64, b: f64| {
            [
                max(a, b).to_bits(),
                m(a > b),
                m(a >= b),
                m(a < b),
                m(a <= b),
                (if a > b { a } else { b }).to_bits(),
                (if a <= b { 0.0 } else { b }).to_bits(),
                b.abs().to_bits(),
                (-b).to_bits(),
                (a.sqrt() / b).to_bits(),
            ]
        };
        fn ops<F: Lane>(a: F, b: F) -> [F; 10] {
            [
                a.max(b),
                a.cmp_gt(b),
                a.cmp_ge(b),
                a.cmp_lt(b),
                a.cmp_le(b),
                a.cmp_gt(b).blend(a, b),
                (!a.cmp_le(b)) & b,
                b.abs(),
                neg(b),
                a.sqrt() / b,
            ]
        }
        // Lane l holds pair (a, b) when l is even and (b, a) when odd, so every lane is
        // checked on both orders.
        fn lanes<F: Lane>(a: f64, b: f64) -> Vec<[u64; 2]> {
            let pick = |l: usize, p: f64, q: f64| if l.is_multiple_of(2) { p } else { q };
            let r = ops(F::from_fn(|l| pick(l, a, b)), F::from_fn(|l| pick(l, b, a)));
            let mut v = Vec::new();
            for l in 0..F::N {
                v.extend(r.iter().map(|x| [l as u64, x.lane(l).to_bits()]));
            }
            v
        }
        fn check<F: Lane>(xs: &[f64], scalar: &dyn Fn(f64, f64) -> [u64; 10]) -> usize {
            let mut n = 0;
            for &a in xs {
                for &b in xs {
                    for (k, [l, bits]) in lanes::<F>(a, b).into_iter().enumerate() {
                        let (p, q) = if l.is_multiple_of(2) { (a, b) } else { (b, a) };
                        assert_eq!(bits, scalar(p, q)[k % 10], "op {} on ({p}, {q})", k % 10);
                        n += 1;
                    }
                }
            }
            n
        }
        assert_eq!(check::<f64x2>(&xs, &scalar), 64 * 2 * 10);
        #[cfg(target_arch = "x86_64")]
        if four_lanes_run_here() {
            assert_eq!(check::<F4>(&xs, &scalar), 64 * 4 * 10);
        }
    }
}
