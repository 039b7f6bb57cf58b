//! A value moving linearly from `start` to `end` over a number of env steps, then staying at
//! `end`: exploration's epsilon, a decaying Adam step size, prioritized replay's beta.

use std::ops::{Add, Mul, Sub};

/// The float a schedule is computed in (its fraction of the way is always an `f64`).
pub trait Real: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {
    /// The fraction of the way, in this float.
    fn from_fraction(fraction: f64) -> Self;
}

impl Real for f64 {
    fn from_fraction(fraction: f64) -> f64 {
        fraction
    }
}

impl Real for f32 {
    fn from_fraction(fraction: f64) -> f32 {
        fraction as f32
    }
}

/// `start + fraction * (end - start)` with `fraction = min(step / steps, 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSchedule<T> {
    pub start: T,
    pub end: T,
    /// Env steps from `start` to `end` (0 counts as 1: `end` from step 1 on).
    pub steps: u64,
}

impl<T: Real> LinearSchedule<T> {
    pub fn new(start: T, end: T, steps: u64) -> LinearSchedule<T> {
        LinearSchedule { start, end, steps }
    }

    /// How far along the schedule is after `step` env steps, in [0, 1].
    pub fn fraction(&self, step: u64) -> f64 {
        (step as f64 / self.steps.max(1) as f64).min(1.0)
    }

    /// The value after `step` env steps, by the formula everywhere: past the end it is
    /// `start + (end - start)`, which can differ from `end` in its last bit.
    pub fn interpolated(&self, step: u64) -> T {
        self.start + T::from_fraction(self.fraction(step)) * (self.end - self.start)
    }

    /// The value after `step` env steps, `end` itself from the schedule's last step on.
    pub fn at(&self, step: u64) -> T {
        if step >= self.steps {
            self.end
        } else {
            self.interpolated(step)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// By hand, 1 -> 0.25 over 4 steps: 1, 0.8125 after one, 0.625 halfway, 0.25 at the end
    /// and past it (every value exact in binary, so both forms agree).
    #[test]
    fn values_by_hand_at_start_middle_end_and_past_it() {
        let s = LinearSchedule::new(1.0f64, 0.25, 4);
        for (step, want) in [(0, 1.0), (1, 0.8125), (2, 0.625), (4, 0.25), (9, 0.25)] {
            assert_eq!(s.at(step), want, "step {step}");
            assert_eq!(s.interpolated(step), want, "step {step}");
        }
        assert_eq!(s.fraction(2), 0.5);
        assert_eq!(s.fraction(100), 1.0);
        let rising = LinearSchedule::new(0.5f32, 1.0, 8);
        assert_eq!(
            [0, 4, 6, 8, 20].map(|step| rising.at(step)),
            [0.5, 0.75, 0.875, 1.0, 1.0]
        );
    }

    /// Past the end, `at` is `end` exactly; `interpolated` is `start + (end - start)`, which in
    /// floating point is not always `end` (1 + (0.05 - 1) here); a schedule of 0 steps is at
    /// its start on step 0 and its end from step 1.
    #[test]
    fn past_the_end_the_two_forms_keep_their_arithmetic() {
        let s = LinearSchedule::new(1.0f64, 0.05, 10);
        assert_eq!(s.at(10), 0.05);
        assert_eq!(s.interpolated(10), 1.0 + (0.05 - 1.0));
        assert_ne!(s.interpolated(10), 0.05);
        let none = LinearSchedule::new(0.5f64, 0.1, 0);
        assert_eq!(
            (none.interpolated(0), none.interpolated(1), none.at(1)),
            (0.5, 0.5 + (0.1 - 0.5), 0.1)
        );
        // In f32 the fraction is rounded to f32 before the product.
        let f = LinearSchedule::new(1e-3f32, 0.0, 3);
        assert_eq!(
            f.interpolated(1),
            1e-3 + (1.0f64 / 3.0) as f32 * (0.0 - 1e-3)
        );
    }
}
