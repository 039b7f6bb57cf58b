//! [`WIDTH`] games' worth of one `f64` quantity, the structure-of-arrays type of the batched core
//! (`sim::block`), and its [`Real`] and [`Cond`] implementations, over which the game's formulas
//! are written once (`sim::num`).
//!
//! Every operation applies the scalar `f64` operation (the same method, in the same order) to each
//! lane, so a lane computes bit for bit what the scalar simulator computes, and no branch depends on
//! one lane: where the scalar code branches, both sides are computed and [`select`] keeps one (a
//! caller may skip a side that no lane needs, [`Mask::any`]). The fixed width lets the compiler turn
//! each operation into a few vector instructions.

use super::num::{Cond, Real};
use super::vec2::{Vec2, V2};
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// Games per lane group: two 256-bit or one 512-bit vector of `f64`.
pub const WIDTH: usize = 8;

/// One `f64` per game.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64s(pub [f64; WIDTH]);

/// One condition per game, as all-ones or all-zero bits (a vector compare's result, so that
/// [`select`] is a bitwise blend and needs no branch).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask(pub [u64; WIDTH]);

macro_rules! lanewise {
    ($($l:ident),* => $e:expr) => {
        F64s(std::array::from_fn(|i| { $(let $l = $l.0[i];)* $e }))
    };
}

macro_rules! compare {
    ($name:ident, $op:tt) => {
        #[inline(always)]
        pub fn $name(self, o: F64s) -> Mask {
            let a = self;
            Mask(std::array::from_fn(|i| Mask::bits(a.0[i] $op o.0[i])))
        }
    };
}

impl F64s {
    #[inline(always)]
    pub fn splat(v: f64) -> F64s {
        F64s([v; WIDTH])
    }

    #[inline(always)]
    pub fn sqrt(self) -> F64s {
        let a = self;
        lanewise!(a => a.sqrt())
    }

    /// [`f64::min`] in each lane.
    #[inline(always)]
    pub fn min(self, o: F64s) -> F64s {
        let a = self;
        lanewise!(a, o => a.min(o))
    }

    /// [`f64::max`] in each lane.
    #[inline(always)]
    pub fn max(self, o: F64s) -> F64s {
        let a = self;
        lanewise!(a, o => a.max(o))
    }

    /// [`f64::clamp`] in each lane.
    #[inline(always)]
    pub fn clamp(self, lo: f64, hi: f64) -> F64s {
        let a = self;
        lanewise!(a => a.clamp(lo, hi))
    }

    #[inline(always)]
    pub fn abs(self) -> F64s {
        let a = self;
        lanewise!(a => a.abs())
    }

    compare!(lt, <);
    compare!(le, <=);
    compare!(gt, >);
    compare!(eq, ==);
}

/// `if mask { a } else { b }` in each lane.
#[inline(always)]
pub fn select(mask: Mask, a: F64s, b: F64s) -> F64s {
    F64s(std::array::from_fn(|i| {
        let m = mask.0[i];
        f64::from_bits((a.0[i].to_bits() & m) | (b.0[i].to_bits() & !m))
    }))
}

impl Mask {
    #[inline(always)]
    pub fn splat(v: bool) -> Mask {
        Mask([Mask::bits(v); WIDTH])
    }

    /// Lane `i`'s condition as all-ones or all-zero bits.
    #[inline(always)]
    pub fn bits(v: bool) -> u64 {
        0u64.wrapping_sub(u64::from(v))
    }

    /// Whether any lane's condition holds: a block may skip work no game needs.
    #[inline(always)]
    pub fn any(&self) -> bool {
        self.0.iter().fold(0, |acc, m| acc | m) != 0
    }

    /// Lane `i`'s condition.
    #[inline(always)]
    pub fn lane(&self, i: usize) -> bool {
        self.0[i] != 0
    }

    /// Lane `i`'s condition as 0 or 1.
    #[inline(always)]
    pub fn count(&self, i: usize) -> usize {
        (self.0[i] & 1) as usize
    }

    /// Sets lane `i`'s condition.
    #[inline(always)]
    pub fn set(&mut self, i: usize, v: bool) {
        self.0[i] = Mask::bits(v);
    }
}

impl BitAnd for Mask {
    type Output = Mask;
    #[inline(always)]
    fn bitand(self, o: Mask) -> Mask {
        Mask(std::array::from_fn(|i| self.0[i] & o.0[i]))
    }
}

impl BitOr for Mask {
    type Output = Mask;
    #[inline(always)]
    fn bitor(self, o: Mask) -> Mask {
        Mask(std::array::from_fn(|i| self.0[i] | o.0[i]))
    }
}

impl Not for Mask {
    type Output = Mask;
    #[inline(always)]
    fn not(self) -> Mask {
        Mask(std::array::from_fn(|i| !self.0[i]))
    }
}

macro_rules! arithmetic {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F64s {
            type Output = F64s;
            #[inline(always)]
            fn $method(self, o: F64s) -> F64s {
                let a = self;
                lanewise!(a, o => a $op o)
            }
        }
        impl $trait<f64> for F64s {
            type Output = F64s;
            #[inline(always)]
            fn $method(self, o: f64) -> F64s {
                let a = self;
                lanewise!(a => a $op o)
            }
        }
        impl $trait<F64s> for f64 {
            type Output = F64s;
            #[inline(always)]
            fn $method(self, o: F64s) -> F64s {
                let a = self;
                lanewise!(o => a $op o)
            }
        }
    };
}

arithmetic!(Add, add, +);
arithmetic!(Sub, sub, -);
arithmetic!(Mul, mul, *);
arithmetic!(Div, div, /);

impl Neg for F64s {
    type Output = F64s;
    #[inline(always)]
    fn neg(self) -> F64s {
        let a = self;
        lanewise!(a => -a)
    }
}

/// One [`Vec2`] per game: the generic vector's operations (`sim::vec2`) on lanes.
pub type Vec2s = V2<F64s>;

impl Vec2s {
    /// Lane `i` as a [`Vec2`].
    #[inline(always)]
    pub fn lane(&self, i: usize) -> Vec2 {
        Vec2::new(self.x.0[i], self.y.0[i])
    }

    #[inline(always)]
    pub fn set_lane(&mut self, i: usize, v: Vec2) {
        self.x.0[i] = v.x;
        self.y.0[i] = v.y;
    }
}

impl Cond for Mask {
    #[inline(always)]
    fn splat(v: bool) -> Mask {
        Mask::splat(v)
    }

    #[inline(always)]
    fn any(self) -> bool {
        Mask::any(&self)
    }
}

impl Real for F64s {
    type Mask = Mask;

    #[inline(always)]
    fn splat(v: f64) -> F64s {
        F64s::splat(v)
    }

    #[inline(always)]
    fn sqrt(self) -> F64s {
        F64s::sqrt(self)
    }

    #[inline(always)]
    fn min(self, o: F64s) -> F64s {
        F64s::min(self, o)
    }

    #[inline(always)]
    fn max(self, o: F64s) -> F64s {
        F64s::max(self, o)
    }

    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> F64s {
        F64s::clamp(self, lo, hi)
    }

    #[inline(always)]
    fn abs(self) -> F64s {
        F64s::abs(self)
    }

    #[inline(always)]
    fn lt(self, o: F64s) -> Mask {
        F64s::lt(self, o)
    }

    #[inline(always)]
    fn le(self, o: F64s) -> Mask {
        F64s::le(self, o)
    }

    #[inline(always)]
    fn gt(self, o: F64s) -> Mask {
        F64s::gt(self, o)
    }

    #[inline(always)]
    fn eq(self, o: F64s) -> Mask {
        F64s::eq(self, o)
    }

    #[inline(always)]
    fn select(mask: Mask, a: F64s, b: F64s) -> F64s {
        select(mask, a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lane equals the scalar operation, signed zeros and the clamp's boundary included.
    #[test]
    fn lanes_are_the_scalar_operations() {
        let xs = [-0.0, 0.0, 1.5, -2.25, 3.0, 1e-13, -7.0, 0.1];
        let ys = [0.0, -0.0, -1.5, 4.0, 3.0, 2.0, 0.3, 0.1];
        let a = F64s(std::array::from_fn(|i| xs[i % xs.len()]));
        let b = F64s(std::array::from_fn(|i| ys[i % ys.len()]));
        let bits = |v: F64s| v.0.map(f64::to_bits);
        for i in 0..WIDTH {
            let (x, y) = (a.0[i], b.0[i]);
            // Rust leaves the sign of min(-0, +0) open (and vector and scalar code differ),
            // so zeros compare by value. The simulator's one such call, a wall's `vel.min(0.0)`,
            // never sees -0: velocities start at +0 and a sum is -0 only when both terms are.
            assert_eq!(a.min(b).0[i], x.min(y));
            assert_eq!(a.max(b).0[i], x.max(y));
            if x != 0.0 || y != 0.0 {
                assert_eq!(bits(a.min(b))[i], x.min(y).to_bits());
                assert_eq!(bits(a.max(b))[i], x.max(y).to_bits());
            }
            assert_eq!(bits(a.clamp(0.0, 1.0))[i], x.clamp(0.0, 1.0).to_bits());
            assert_eq!(bits(a / (b + 1.0))[i], (x / (y + 1.0)).to_bits());
            assert_eq!(
                bits((a * b - b).abs().sqrt())[i],
                (x * y - y).abs().sqrt().to_bits()
            );
            let v = Vec2s::new(a, b);
            let s = Vec2::new(x, y);
            assert_eq!(v.normalized_or_zero().lane(i), s.normalized_or_zero());
            assert_eq!(v.clamp_norm(1.0).lane(i), s.clamp_norm(1.0));
            assert_eq!(a.gt(b).lane(i), x > y);
        }
        let m = a.lt(b);
        assert_eq!(select(m, a, b).0[3], -2.25);
        assert_eq!(select(m, a, b).0[2], -1.5);
    }
}
