//! The number types the right-hand side is generic over.
//!
//! - [`Real`]: a real number or a batch of them, the type of every parameter, time term
//!   and phase term: `f64` for one job, [`F64x`] for `L` jobs advanced together (one per
//!   SIMD lane).
//! - [`Scalar`]: what the state is made of: a [`Real`] itself for the trajectory, or a
//!   [`Dual`] over it for the exact Jacobian–vector product (section 11's tangent).
//!
//! Every lane of an [`F64x`] is computed with exactly the operations, in exactly the
//! order, that `f64` uses; no operation is fused (Rust never contracts a·b + c into an
//! FMA). A branch of the model is a per-lane [`Real::select`], so a lane computes the
//! arm its scalar twin takes (the other arm's value is discarded, never mixed in). So
//! every lane's result is bit-for-bit the scalar result of its job. `Dual`'s real part
//! is computed with exactly the operations of its real type (a/b is `a.re / b.re`,
//! never `a.re * (1/b.re)`), so the real part of a dual evaluation is bit-for-bit the
//! real evaluation.

// Lane loops index several arrays in step; index loops say so plainly.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A real number (`f64`) or a batch of `L` of them ([`F64x`]): the arithmetic, the
/// comparisons and the selects the model needs.
pub trait Real:
    Copy
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// The result of a comparison: `bool`, or one per lane.
    type Mask: Copy;
    /// `v` in every lane.
    fn splat(v: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// `f64::max` per lane (a NaN operand gives the other one).
    fn max(self, o: Self) -> Self;
    /// `f64::copysign` per lane.
    fn copysign(self, sign: Self) -> Self;
    fn gt(self, o: Self) -> Self::Mask;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
    fn is_nan(self) -> Self::Mask;
    /// Per lane: `a` where `m`, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// [`Real::select`] of two computed arms: `f64` computes only the arm it takes (the
    /// branch of the scalar code), a batch computes both and selects per lane.
    fn select_with(m: Self::Mask, a: impl FnOnce() -> Self, b: impl FnOnce() -> Self) -> Self;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn eq(self, o: Self) -> bool {
        self == o
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn select_with(m: bool, a: impl FnOnce() -> Self, b: impl FnOnce() -> Self) -> Self {
        if m {
            a()
        } else {
            b()
        }
    }
}

/// `L` f64 values, one per SIMD lane: every operation is the f64 operation per lane
/// (written as loops over the lanes, which the compiler turns into vector instructions
/// inside a `#[target_feature]` kernel; see `integrate::lanes`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct F64x<const L: usize>(pub [f64; L]);

macro_rules! lanes_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for F64x<L> {
            type Output = Self;
            #[inline(always)]
            #[allow(clippy::assign_op_pattern)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for i in 0..L {
                    r[i] = r[i] $op o.0[i];
                }
                F64x(r)
            }
        }
        impl<const L: usize> $tr<f64> for F64x<L> {
            type Output = Self;
            #[inline(always)]
            #[allow(clippy::assign_op_pattern)]
            fn $f(self, o: f64) -> Self {
                let mut r = self.0;
                for x in r.iter_mut() {
                    *x = *x $op o;
                }
                F64x(r)
            }
        }
    };
}
lanes_binop!(Add, add, +);
lanes_binop!(Sub, sub, -);
lanes_binop!(Mul, mul, *);
lanes_binop!(Div, div, /);

impl<const L: usize> Neg for F64x<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = -*x;
        }
        F64x(r)
    }
}

impl<const L: usize> F64x<L> {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = self.0;
        for x in r.iter_mut() {
            *x = f(*x);
        }
        F64x(r)
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = self.0;
        for i in 0..L {
            r[i] = f(r[i], o.0[i]);
        }
        F64x(r)
    }
    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f64, f64) -> bool) -> [bool; L] {
        let mut m = [false; L];
        for i in 0..L {
            m[i] = f(self.0[i], o.0[i]);
        }
        m
    }
}

impl<const L: usize> Real for F64x<L> {
    type Mask = [bool; L];
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F64x([v; L])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> [bool; L] {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> [bool; L] {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> [bool; L] {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> [bool; L] {
        self.cmp(o, |a, b| a >= b)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> [bool; L] {
        self.cmp(o, |a, b| a == b)
    }
    #[inline(always)]
    fn is_nan(self) -> [bool; L] {
        self.cmp(self, |a, b| a != b)
    }
    #[inline(always)]
    fn select(m: [bool; L], a: Self, b: Self) -> Self {
        let mut r = b.0;
        for i in 0..L {
            r[i] = if m[i] { a.0[i] } else { r[i] };
        }
        F64x(r)
    }
    #[inline(always)]
    fn select_with(m: [bool; L], a: impl FnOnce() -> Self, b: impl FnOnce() -> Self) -> Self {
        <Self as Real>::select(m, a(), b())
    }
}

/// Arithmetic the right-hand side needs of the state's number type, over the real type
/// [`Scalar::R`] of the parameters.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + Add<<Self as Scalar>::R, Output = Self>
    + Sub<<Self as Scalar>::R, Output = Self>
    + Mul<<Self as Scalar>::R, Output = Self>
    + Div<<Self as Scalar>::R, Output = Self>
{
    /// The real type of the parameters (`f64`, or `F64x<L>` in lanes).
    type R: Real;
    /// A constant (zero derivative).
    fn cst(v: f64) -> Self;
    /// The real part.
    fn re(self) -> Self::R;
    fn sqrt(self) -> Self;
    fn atan(self) -> Self;
    /// Per lane: `a` where `m`, else `b` (value and derivative alike).
    fn select(m: <Self::R as Real>::Mask, a: Self, b: Self) -> Self;
}

impl<R: Real> Scalar for R {
    type R = R;
    #[inline(always)]
    fn cst(v: f64) -> Self {
        R::splat(v)
    }
    #[inline(always)]
    fn re(self) -> R {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Real::sqrt(self)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        atan(self)
    }
    #[inline(always)]
    fn select(m: R::Mask, a: Self, b: Self) -> Self {
        <R as Real>::select(m, a, b)
    }
}

/// Arc tangent to within about one ulp, inlinable (the bearing force's only
/// transcendental, twice per right-hand side). Cephes' reduction to |x| ≤ 0.66 and its
/// degree 4/5 rational approximation in x²; tested against `f64::atan` over the whole
/// line in `tests/it/oracles.rs`. Written once for f64 and for lanes: the reduction's
/// branches are selects, so every lane is the f64 result.
#[inline(always)]
pub fn atan<R: Real>(x: R) -> R {
    const T3P8: f64 = 2.414_213_562_373_095; // tan(3π/8)
    const MOREBITS: f64 = 6.123_233_995_736_766e-17; // π/2 − fl(π/2)
    const P: [f64; 5] = [
        -8.750_608_600_031_904e-1,
        -1.615_753_718_733_365e1,
        -7.500_855_792_314_705e1,
        -1.228_866_684_490_136e2,
        -6.485_021_904_942_025e1,
    ];
    const Q: [f64; 5] = [
        2.485_846_490_142_306e1,
        1.650_270_098_316_988_5e2,
        4.328_810_604_912_902_5e2,
        4.853_903_996_359_137e2,
        1.945_506_571_482_614e2,
    ];
    let a = x.abs();
    let big = a.gt(R::splat(T3P8));
    let small = a.le(R::splat(0.66));
    let r = R::select_with(big, || R::splat(-1.0) / a, || R::select_with(small, || a, || (a - 1.0) / (a + 1.0)));
    let pick = |b: f64, s: f64, m: f64| R::select(big, R::splat(b), R::select(small, R::splat(s), R::splat(m)));
    let base = pick(std::f64::consts::FRAC_PI_2, 0.0, std::f64::consts::FRAC_PI_4);
    let more = pick(MOREBITS, 0.0, 0.5 * MOREBITS);
    let z = r * r;
    let num = (((z * P[0] + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let den = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    let y = base + (r * (z * num / den) + r + more);
    R::select(x.is_nan(), x, y.copysign(x))
}

/// A forward-mode dual number re + du·ε with ε² = 0, over a real type (f64, or lanes).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dual<R = f64> {
    pub re: R,
    pub du: R,
}

impl<R: Real> Dual<R> {
    #[inline(always)]
    pub fn new(re: R, du: R) -> Self {
        Dual { re, du }
    }
}

impl<R: Real> Add for Dual<R> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Dual::new(self.re + o.re, self.du + o.du)
    }
}
impl<R: Real> Sub for Dual<R> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Dual::new(self.re - o.re, self.du - o.du)
    }
}
impl<R: Real> Mul for Dual<R> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Dual::new(self.re * o.re, self.du * o.re + self.re * o.du)
    }
}
impl<R: Real> Div for Dual<R> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let q = self.re / o.re;
        Dual::new(q, (self.du - q * o.du) / o.re)
    }
}
impl<R: Real> Neg for Dual<R> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Dual::new(-self.re, -self.du)
    }
}

macro_rules! dual_real_ops {
    ($rhs:ty, [$($g:tt)*], $ty:ty) => {
        impl<$($g)*> Add<$rhs> for $ty {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: $rhs) -> Self {
                Dual::new(self.re + o, self.du)
            }
        }
        impl<$($g)*> Sub<$rhs> for $ty {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: $rhs) -> Self {
                Dual::new(self.re - o, self.du)
            }
        }
        impl<$($g)*> Mul<$rhs> for $ty {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: $rhs) -> Self {
                Dual::new(self.re * o, self.du * o)
            }
        }
        impl<$($g)*> Div<$rhs> for $ty {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: $rhs) -> Self {
                Dual::new(self.re / o, self.du / o)
            }
        }
    };
}
// by the real type itself (f64 for `Dual<f64>`), and by an f64 constant in lanes
dual_real_ops!(R, [R: Real], Dual<R>);
dual_real_ops!(f64, [const L: usize], Dual<F64x<L>>);

macro_rules! dual_scalar {
    ([$($g:tt)*], $r:ty) => {
        impl<$($g)*> Scalar for Dual<$r> {
            type R = $r;
            #[inline(always)]
            fn cst(v: f64) -> Self {
                Dual::new(<$r as Real>::splat(v), <$r as Real>::splat(0.0))
            }
            #[inline(always)]
            fn re(self) -> $r {
                self.re
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                let r = Real::sqrt(self.re);
                Dual::new(r, self.du / (r * 2.0))
            }
            #[inline(always)]
            fn atan(self) -> Self {
                Dual::new(atan(self.re), self.du / (self.re * self.re + 1.0))
            }
            #[inline(always)]
            fn select(m: <$r as Real>::Mask, a: Self, b: Self) -> Self {
                Dual::new(<$r as Real>::select(m, a.re, b.re), <$r as Real>::select(m, a.du, b.du))
            }
        }
    };
}
dual_scalar!([], f64);
dual_scalar!([const L: usize], F64x<L>);
