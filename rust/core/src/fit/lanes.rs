//! Four f64 lanes as a plain array, for the fit's inner loops on CPUs with AVX2.
//!
//! The wheel is built for the baseline x86-64 (SSE2), where `wide::f64x4` is two 128-bit halves.
//! [`L4`] spells every operation of `wide::f64x4` that the fit uses as four scalar operations,
//! in wide's order (its SSE2 code paths: no fused multiply-add, its rounding trick, its
//! NaN-aware max/min, its exp and ln polynomials); compiled inside a
//! `#[target_feature(enable = "avx2")]` function the compiler turns each into one 256-bit
//! instruction. IEEE operations round the same whatever the vector width, so the results are
//! the same bits as `wide::f64x4` on SSE2 (tested in `fit.rs`): the fit does not depend on the CPU.

/// `fn name(args) -> T` running `generic::<L4>` on AVX2 where the CPU has it, else
/// `generic::<f64x4>` (SSE2): the same operations, on 256-bit registers where they exist, and the
/// same bits (`fit/lanes.rs`). Also defines `avx2_name`, the body compiled for AVX2.
macro_rules! lanes_dispatch {
    ($(#[$doc:meta])* $vis:vis fn $name:ident / $avx:ident ($($arg:ident: $ty:ty),*) -> $ret:ty = $generic:ident) => {
        $(#[$doc])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if crate::fit::lanes::avx2() {
                // SAFETY: the CPU has AVX2 (checked at run time), all that the function requires.
                #[allow(unsafe_code)]
                return unsafe { $avx($($arg),*) };
            }
            $generic::<wide::f64x4>($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx($($arg: $ty),*) -> $ret {
            $generic::<crate::fit::lanes::L4>($($arg),*)
        }
    };
}

use crate::real::Real;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};
use wide::f64x4;

/// What the fit's generic loops need of a four-lane number type.
pub(crate) trait Lanes: Real + AddAssign {
    const ZERO: Self;
    fn of(v: &f64x4) -> Self;
    /// Four consecutive values (a slice of exactly four, e.g. from `chunks_exact(4)`).
    #[inline(always)]
    fn load(v: &[f64]) -> Self {
        Self::of(&f64x4::from(<[f64; 4]>::try_from(v).expect("four lanes")))
    }
    fn store(self) -> f64x4;
    /// (l0 + l1) + (l2 + l3), the fit's fixed order of summing lanes.
    fn sum(self) -> f64;
    fn to_array(self) -> [f64; 4];
    /// Per lane, `t` where self < `bound`, else `f` (wide's `cmp_lt` and `blend`).
    fn select_lt(self, bound: Self, t: Self, f: Self) -> Self;
}

impl Lanes for f64x4 {
    const ZERO: f64x4 = f64x4::ZERO;
    #[inline(always)]
    fn of(v: &f64x4) -> f64x4 {
        *v
    }
    #[inline(always)]
    fn store(self) -> f64x4 {
        self
    }
    #[inline(always)]
    fn sum(self) -> f64 {
        let l = f64x4::to_array(self);
        (l[0] + l[1]) + (l[2] + l[3])
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        f64x4::to_array(self)
    }
    #[inline(always)]
    fn select_lt(self, bound: f64x4, t: f64x4, f: f64x4) -> f64x4 {
        use wide::CmpLt;
        self.cmp_lt(bound).blend(t, f)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct L4(pub [f64; 4]);

impl L4 {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> L4 {
        let a = self.0;
        L4([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }
    #[inline(always)]
    fn zip(self, o: L4, f: impl Fn(f64, f64) -> f64) -> L4 {
        let (a, b) = (self.0, o.0);
        L4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for L4 {
            type Output = L4;
            #[inline(always)]
            fn $f(self, o: L4) -> L4 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for L4 {
    type Output = L4;
    /// wide: `0 − x` (not a sign flip: −0 stays +0).
    #[inline(always)]
    fn neg(self) -> L4 {
        self.map(|a| 0.0 - a)
    }
}

impl AddAssign for L4 {
    #[inline(always)]
    fn add_assign(&mut self, o: L4) {
        *self = *self + o;
    }
}

impl Lanes for L4 {
    const ZERO: L4 = L4([0.0; 4]);
    #[inline(always)]
    fn of(v: &f64x4) -> L4 {
        L4(*v.as_array_ref())
    }
    #[inline(always)]
    fn store(self) -> f64x4 {
        f64x4::from(self.0)
    }
    /// The accumulator leaves the registers first: seeing the lanes summed in pairs, the
    /// compiler would otherwise keep accumulators as pairs of 128-bit halves, shuffled.
    #[inline(always)]
    fn sum(self) -> f64 {
        let l = std::hint::black_box(self.0);
        (l[0] + l[1]) + (l[2] + l[3])
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        self.0
    }
    #[inline(always)]
    fn select_lt(self, bound: L4, t: L4, f: L4) -> L4 {
        self.lt(bound).blend(t, f)
    }
}

/// Four u64 lanes (bit patterns and masks of all ones or zeros).
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct U4([u64; 4]);

impl U4 {
    #[inline(always)]
    fn zip(self, o: U4, f: impl Fn(u64, u64) -> u64) -> U4 {
        let (a, b) = (self.0, o.0);
        U4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(u64) -> u64) -> U4 {
        let a = self.0;
        U4([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }
    #[inline(always)]
    fn and(self, o: U4) -> U4 {
        self.zip(o, |a, b| a & b)
    }
    #[inline(always)]
    fn or(self, o: U4) -> U4 {
        self.zip(o, |a, b| a | b)
    }
    #[inline(always)]
    fn not(self) -> U4 {
        self.map(|a| !a)
    }
    #[inline(always)]
    fn f(self) -> L4 {
        let a = self.0;
        L4([f64::from_bits(a[0]), f64::from_bits(a[1]), f64::from_bits(a[2]), f64::from_bits(a[3])])
    }
    #[inline(always)]
    fn splat(v: u64) -> U4 {
        U4([v; 4])
    }
    /// wide's blend: the lanes of `t` where the mask is set, else those of `f`. A lane select
    /// (the masks are all ones or all zeros, where wide's bitwise blend gives the same).
    #[inline(always)]
    fn blend(self, t: L4, f: L4) -> L4 {
        let (m, t, f) = (self.0, t.0, f.0);
        let pick = |m: u64, t: f64, f: f64| if m != 0 { t } else { f };
        L4([pick(m[0], t[0], f[0]), pick(m[1], t[1], f[1]), pick(m[2], t[2], f[2]), pick(m[3], t[3], f[3])])
    }
}

#[inline(always)]
fn mask(c: bool) -> u64 {
    if c {
        u64::MAX
    } else {
        0
    }
}

impl L4 {
    #[inline(always)]
    fn u(self) -> U4 {
        let a = self.0;
        U4([a[0].to_bits(), a[1].to_bits(), a[2].to_bits(), a[3].to_bits()])
    }
    #[inline(always)]
    fn gt(self, o: L4) -> U4 {
        let (a, b) = (self.0, o.0);
        U4([mask(a[0] > b[0]), mask(a[1] > b[1]), mask(a[2] > b[2]), mask(a[3] > b[3])])
    }
    #[inline(always)]
    fn lt(self, o: L4) -> U4 {
        o.gt(self)
    }
    /// wide's `is_finite`: exponent bits not all ones.
    #[inline(always)]
    fn is_finite(self) -> U4 {
        const M: u64 = 0xFFE0_0000_0000_0000;
        self.u().map(|b| mask((b << 1) & M != M))
    }
    /// wide's f64x2 `round` without SSE4.1: (x + m) − m with m = ±2⁵² (the sign of x).
    #[inline(always)]
    fn round(self) -> L4 {
        let sign = self.u().and(U4::splat(0x8000_0000_0000_0000));
        let m = U4::splat(0x4330_0000_0000_0000).or(sign).f();
        self + m - m
    }
}

#[inline(always)]
fn sp(v: f64) -> L4 {
    L4([v; 4])
}

/// wide's `f64x4::exp` (SSE2 path).
#[inline(always)]
fn exp4(x: L4) -> L4 {
    let (p2, p3, p4, p5, p6, p7) = (sp(1.0 / 2.0), sp(1.0 / 6.0), sp(1. / 24.), sp(1. / 120.), sp(1. / 720.), sp(1. / 5040.));
    let (p8, p9, p10, p11, p12, p13) =
        (sp(1. / 40320.), sp(1. / 362880.), sp(1. / 3628800.), sp(1. / 39916800.), sp(1. / 479001600.), sp(1. / 6227020800.));
    let (ln2d_hi, ln2d_lo) = (sp(0.693145751953125), sp(1.428_606_820_309_417_3E-6));
    let (pow2_52, bias) = (sp(4503599627370496.0), sp(1023.0));
    let r = (x * sp(std::f64::consts::LOG2_E)).round();
    // mul_neg_add(m, a) = a − self·m; mul_add(m, a) = self·m + a (no fusion on SSE2).
    let v = x - r * ln2d_hi;
    let v = v - r * ln2d_lo;
    // polynomial_13
    let v2 = v * v;
    let v4 = v2 * v2;
    let v8 = v4 * v4;
    let hi = v4 * (v * p13 + p12) + (v2 * (v * p11 + p10) + (v * p9 + p8));
    let lo = v4 * (v2 * (v * p7 + p6) + (v * p5 + p4)) + (v2 * (v * p3 + p2) + v);
    let z = v8 * hi + lo;
    // vm_pow2n
    let a = r + (bias + pow2_52);
    let n2 = a.u().map(|b| b << 52).f();
    let z = (z + sp(1.0)) * n2;
    let abs = x.u().and(U4::splat(i64::MAX as u64)).f();
    let in_range = abs.lt(sp(708.39)).and(x.is_finite());
    in_range.blend(z, L4([0.0; 4]))
}

/// wide's `f64x4::ln` (SSE2 path) for the fit's positive normal arguments; for other arguments
/// (never the fit's: m + ε ≥ 1e-9) ∞ and NaN give themselves and the rest NaN, where wide's
/// special cases differ in their bits.
#[inline(always)]
fn ln4(x1: L4) -> L4 {
    let half = sp(0.5);
    let (p0, p1, p2, p3, p4, p5) = (
        sp(7.708_387_337_558_854),
        sp(1.793_686_785_078_198_3E1),
        sp(1.449_892_253_416_109_3E1),
        sp(4.705_791_198_788_817),
        sp(4.974_949_949_767_47E-1),
        sp(1.018_756_638_045_809_3E-4),
    );
    let (q0, q1, q2, q3, q4) = (
        sp(2.312_516_201_267_653_3E1),
        sp(7.115_447_506_185_639E1),
        sp(8.298_752_669_127_767E1),
        sp(4.522_791_458_375_322_5E1),
        sp(1.128_735_871_891_674_6E1),
    );
    let (ln2f_hi, ln2f_lo) = (sp(0.693359375), sp(-2.12194440e-4));
    let pow2_52 = 4503599627370496.0f64;
    let bias = 1023.0f64;
    let bits = x1.u();
    // fraction_2 and exponent
    let x = bits.and(U4::splat(0x000F_FFFF_FFFF_FFFF)).or(U4::splat(0x3FE0_0000_0000_0000)).f();
    let e = bits.map(|b| b >> 52).or(U4::splat(pow2_52.to_bits())).f() - sp(pow2_52 + bias);
    let m = x.gt(sp(std::f64::consts::SQRT_2) * half);
    let x = m.not().blend(x + x, x);
    let one = sp(1.0);
    let fe = m.blend(e + one, e);
    let x = x - one;
    // polynomial_5
    let x2 = x * x;
    let x4 = x2 * x2;
    let px = (p3 * x + p2) * x2 + ((p5 * x + p4) * x4 + (p1 * x + p0));
    let px = x2 * x * px;
    // polynomial_5n
    let qx = x2 * (x * q3 + q2) + (x4 * (q4 + x) + (x * q1 + q0));
    let res = px / qx;
    let res = fe * ln2f_lo + res;
    let res = res + (x - x2 * half);
    let res = fe * ln2f_hi + res;
    let res = x1.lt(sp(1.17549435E-38)).blend(sp(f64::NAN), res);
    x1.is_finite().blend(res, x1)
}

impl Real for L4 {
    #[inline(always)]
    fn splat(v: f64) -> L4 {
        L4([v; 4])
    }
    #[inline(always)]
    fn sqrt(self) -> L4 {
        self.map(f64::sqrt)
    }
    /// wide's `max` on SSE2: maxpd (`self > o ? self : o`), but `self` where `o` is NaN.
    #[inline(always)]
    fn max(self, o: L4) -> L4 {
        let (a, b) = (self.0, o.0);
        let pick = |a: f64, b: f64| if b.is_nan() || a > b { a } else { b };
        L4([pick(a[0], b[0]), pick(a[1], b[1]), pick(a[2], b[2]), pick(a[3], b[3])])
    }
    /// wide's `min` on SSE2: minpd (`self < o ? self : o`), but `self` where `o` is NaN.
    #[inline(always)]
    fn min(self, o: L4) -> L4 {
        let (a, b) = (self.0, o.0);
        let pick = |a: f64, b: f64| if b.is_nan() || a < b { a } else { b };
        L4([pick(a[0], b[0]), pick(a[1], b[1]), pick(a[2], b[2]), pick(a[3], b[3])])
    }
    #[inline(always)]
    fn exp(self) -> L4 {
        exp4(self)
    }
    #[inline(always)]
    fn ln(self) -> L4 {
        ln4(self)
    }
}

/// Whether this CPU runs the AVX2 loops (detected once; the standard library caches it).
#[inline]
pub(crate) fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every operation gives wide's bits, over the ranges the fit uses and beyond.
    #[test]
    fn lanes_match_wide_bit_for_bit() {
        let mut xs = vec![0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e-9, 708.0, -708.0, 708.5, -709.0, 1e300, f64::INFINITY, f64::NEG_INFINITY];
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        for k in 0..20000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            xs.push(match k % 4 {
                0 => (u - 0.5) * 1500.0,      // exp arguments
                1 => (u * 60.0 - 45.0).exp(), // ln arguments, 1e-20 … 1e6
                2 => u * 2.0 - 0.5,           // cosines, clamped
                _ => f64::from_bits(s >> 1),  // any positive bits
            });
        }
        let bits = |v: [f64; 4]| v.map(f64::to_bits);
        for c in xs.chunks_exact(4) {
            let a = [c[0], c[1], c[2], c[3]];
            let b = [c[3], c[0], c[1], c[2]];
            let (w, v) = (f64x4::from(a), L4(a));
            let (wb, vb) = (f64x4::from(b), L4(b));
            assert_eq!(bits(Real::exp(w).to_array()), bits(Real::exp(v).0), "exp {a:?}");
            if a.iter().all(|&x| x >= 1.17549435E-38 && x.is_finite()) {
                assert_eq!(bits(Real::ln(w).to_array()), bits(Real::ln(v).0), "ln {a:?}");
            }
            assert_eq!(bits(Real::max(w, wb).to_array()), bits(Real::max(v, vb).0));
            assert_eq!(bits(Real::min(w, wb).to_array()), bits(Real::min(v, vb).0));
            assert_eq!(bits(Real::clamp01(w).to_array()), bits(Real::clamp01(v).0));
            assert_eq!(bits((-w).to_array()), bits((-v).0));
            assert_eq!(bits(Real::sqrt(w).to_array()), bits(Real::sqrt(v).0));
            assert_eq!(bits((w / wb).to_array()), bits((v / vb).0));
        }
        let nan = [f64::NAN, 1.0, -2.0, 0.0];
        let (w, v) = (f64x4::from(nan), L4(nan));
        assert_eq!(
            bits(Real::max(w, f64x4::from([1.0, f64::NAN, 0.0, f64::NAN])).to_array()),
            bits(Real::max(v, L4([1.0, f64::NAN, 0.0, f64::NAN])).0)
        );
        assert_eq!(bits(Real::exp(w).to_array()), bits(Real::exp(v).0));
    }
}
