//! Element-wise inner loops of the MLP and Adam, compiled twice.
//!
//! The crate is built for baseline x86-64 (SSE2), where these loops vectorise
//! 4 wide. faer picks AVX2/AVX-512 kernels at run time for its products; to
//! do the same for the hand-written loops, each kernel here has a plain body
//! (`#[inline(always)]`) that is also instantiated inside a
//! `#[target_feature(enable = "avx2")]` wrapper, and the wrapper is used when
//! the CPU reports AVX2. Only lane-wise operations are vectorised (no FMA
//! contraction, no reassociation), so both versions give bit-identical
//! results.

use faer::Mat;

/// Calls `$generic(args)` through its AVX2 instantiation `$avx2` when the CPU
/// supports AVX2, else directly.
macro_rules! dispatch {
    ($avx2:ident, $generic:ident ( $($arg:expr),* $(,)? )) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the wrapper only enables AVX2, which the CPU was
                // just reported to support.
                return unsafe { $avx2($($arg),*) };
            }
        }
        $generic($($arg),*)
    }};
}

/// Declares `$avx2` as `$generic` compiled with AVX2 enabled.
macro_rules! avx2_instance {
    ($avx2:ident = $generic:ident ( $($arg:ident : $ty:ty),* ) $(-> $ret:ty)?) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx2($($arg: $ty),*) $(-> $ret)? {
            $generic($($arg),*)
        }
    };
}

#[inline(always)]
fn relu(x: f32) -> f32 {
    // A select that lets NaN through, so a diverging network shows up as NaN
    // Q-values instead of silently clamped zeros.
    if x < 0.0 {
        0.0
    } else {
        x
    }
}

/// One dense layer for a single sample: `y = W x + b`, then ReLU if `relu_out`.
pub(crate) fn dense_single(w: &Mat<f32>, bias: &[f32], x: &[f32], y: &mut [f32], relu_out: bool) {
    dispatch!(
        dense_single_avx2,
        dense_single_generic(w, bias, x, y, relu_out)
    )
}

avx2_instance!(dense_single_avx2 = dense_single_generic(w: &Mat<f32>, bias: &[f32], x: &[f32], y: &mut [f32], relu_out: bool));

#[inline(always)]
fn dense_single_generic(w: &Mat<f32>, bias: &[f32], x: &[f32], y: &mut [f32], relu_out: bool) {
    let n_out = w.nrows();
    let x = &x[..w.ncols()];
    let y = &mut y[..n_out];
    // Rows go in register-sized blocks whose partial sums stay in registers
    // across all input columns; a plain column axpy would load and store all
    // of y once per input.
    let mut r0 = 0;
    while n_out - r0 >= 64 {
        dense_rows::<64>(w, bias, x, y, r0);
        r0 += 64;
    }
    if n_out - r0 >= 32 {
        dense_rows::<32>(w, bias, x, y, r0);
        r0 += 32;
    }
    if n_out - r0 >= 16 {
        dense_rows::<16>(w, bias, x, y, r0);
        r0 += 16;
    }
    if n_out - r0 >= 8 {
        dense_rows::<8>(w, bias, x, y, r0);
        r0 += 8;
    }
    if r0 < n_out {
        // Fewer than 8 rows left (e.g. the 5 Q-values): column axpys.
        let y = &mut y[r0..];
        y.copy_from_slice(&bias[r0..]);
        for (j, &xj) in x.iter().enumerate() {
            if xj != 0.0 {
                for (y, &w) in y.iter_mut().zip(&w.col_as_slice(j)[r0..]) {
                    *y += w * xj;
                }
            }
        }
    }
    if relu_out {
        y.iter_mut().for_each(|y| *y = relu(*y));
    }
}

/// Rows `r0..r0 + B` of `y = W x + b`.
#[inline(always)]
fn dense_rows<const B: usize>(w: &Mat<f32>, bias: &[f32], x: &[f32], y: &mut [f32], r0: usize) {
    let mut acc: [f32; B] = bias[r0..r0 + B].try_into().expect("B rows");
    for (j, &xj) in x.iter().enumerate() {
        // A zero input (about half of the ReLU outputs) skips its column.
        if xj == 0.0 {
            continue;
        }
        let col: &[f32; B] = w.col_as_slice(j)[r0..r0 + B].try_into().expect("B rows");
        for (a, &w) in acc.iter_mut().zip(col) {
            *a += w * xj;
        }
    }
    y[r0..r0 + B].copy_from_slice(&acc);
}

/// Adds `bias` to the first `batch` columns of `z`, then applies ReLU if
/// `relu_out`: the fused epilogue of a batched layer.
pub(crate) fn bias_act(z: &mut Mat<f32>, bias: &[f32], batch: usize, relu_out: bool) {
    dispatch!(bias_act_avx2, bias_act_generic(z, bias, batch, relu_out))
}

avx2_instance!(bias_act_avx2 = bias_act_generic(z: &mut Mat<f32>, bias: &[f32], batch: usize, relu_out: bool));

#[inline(always)]
fn bias_act_generic(z: &mut Mat<f32>, bias: &[f32], batch: usize, relu_out: bool) {
    for j in 0..batch {
        let col = z.col_as_slice_mut(j);
        if relu_out {
            for (z, &b) in col.iter_mut().zip(bias) {
                *z = relu(*z + b);
            }
        } else {
            for (z, &b) in col.iter_mut().zip(bias) {
                *z += b;
            }
        }
    }
}

/// Zeroes `delta` wherever the matching ReLU output `act` is not positive,
/// for the first `batch` columns (relu'(z) = [z > 0] = [relu(z) > 0]).
pub(crate) fn relu_mask(delta: &mut Mat<f32>, act: &Mat<f32>, batch: usize) {
    dispatch!(relu_mask_avx2, relu_mask_generic(delta, act, batch))
}

avx2_instance!(relu_mask_avx2 = relu_mask_generic(delta: &mut Mat<f32>, act: &Mat<f32>, batch: usize));

#[inline(always)]
fn relu_mask_generic(delta: &mut Mat<f32>, act: &Mat<f32>, batch: usize) {
    for j in 0..batch {
        let a = act.col_as_slice(j);
        for (d, &a) in delta.col_as_slice_mut(j).iter_mut().zip(a) {
            *d = if a > 0.0 { *d } else { 0.0 };
        }
    }
}

/// Sum of squares in `f64`.
pub(crate) fn sum_squares(xs: &[f32]) -> f64 {
    dispatch!(sum_squares_avx2, sum_squares_generic(xs))
}

avx2_instance!(sum_squares_avx2 = sum_squares_generic(xs: &[f32]) -> f64);

#[inline(always)]
fn sum_squares_generic(xs: &[f32]) -> f64 {
    // Eight independent accumulators: a single running sum is one long
    // dependency chain the compiler may not reorder, so it cannot vectorise.
    const LANES: usize = 8;
    let mut acc = [0.0f64; LANES];
    let chunks = xs.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (a, &x) in acc.iter_mut().zip(chunk) {
            let x = f64::from(x);
            *a += x * x;
        }
    }
    let tail: f64 = tail.iter().map(|&x| f64::from(x) * f64::from(x)).sum();
    acc.iter().sum::<f64>() + tail
}

/// The quantile Huber loss's sums over one sample's targets for one quantile (QR-DQN,
/// `learn::dqn::quantile`): `(sum_k w(u_k) L(u_k), sum_k w(u_k) L'(u_k))` with `u_k = T_k -
/// theta`, `w = |tau - 1{u < 0}|` and `L` the Huber loss of threshold `kappa` (before the
/// division by kappa). It runs `N^2` times a sample, the hottest loop of a quantile update.
pub(crate) fn quantile_pair_sums(targets: &[f32], theta: f32, tau: f32, kappa: f32) -> (f32, f32) {
    dispatch!(
        quantile_pair_sums_avx2,
        quantile_pair_sums_generic(targets, theta, tau, kappa)
    )
}

avx2_instance!(quantile_pair_sums_avx2 = quantile_pair_sums_generic(targets: &[f32], theta: f32, tau: f32, kappa: f32) -> (f32, f32));

#[inline(always)]
fn quantile_pair_sums_generic(targets: &[f32], theta: f32, tau: f32, kappa: f32) -> (f32, f32) {
    // Branch-free (a clamp's panic path or a branch on the sign would stop the loop from
    // vectorising), in eight lanes added in a fixed order.
    const LANES: usize = 8;
    let term = |t: f32| {
        let u = t - theta;
        let below = f32::from(u < 0.0);
        let weight = tau + below * (1.0 - 2.0 * tau);
        let clamped = u.max(-kappa).min(kappa);
        // Huber: u^2 / 2 inside the threshold, kappa (|u| - kappa / 2) outside.
        (weight * clamped * (u - 0.5 * clamped), weight * clamped)
    };
    let (mut loss, mut grad) = ([0.0f32; LANES], [0.0f32; LANES]);
    let chunks = targets.chunks_exact(LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for lane in 0..LANES {
            let (l, g) = term(chunk[lane]);
            loss[lane] += l;
            grad[lane] += g;
        }
    }
    for (lane, &t) in rest.iter().enumerate() {
        let (l, g) = term(t);
        loss[lane] += l;
        grad[lane] += g;
    }
    (loss.iter().sum(), grad.iter().sum())
}

/// Multiplies every entry by `factor`.
pub(crate) fn scale(xs: &mut [f32], factor: f32) {
    dispatch!(scale_avx2, scale_generic(xs, factor))
}

avx2_instance!(scale_avx2 = scale_generic(xs: &mut [f32], factor: f32));

#[inline(always)]
fn scale_generic(xs: &mut [f32], factor: f32) {
    xs.iter_mut().for_each(|x| *x *= factor);
}

/// Per-step constants of an Adam update.
#[derive(Clone, Copy)]
pub(crate) struct AdamCoefficients {
    pub beta1: f32,
    pub beta2: f32,
    /// `lr / (1 - beta1^t)`.
    pub step_size: f32,
    /// `1 / sqrt(1 - beta2^t)`.
    pub inv_sqrt_correction2: f32,
    pub epsilon: f32,
}

/// One Adam update of a parameter slice and its moment slices.
pub(crate) fn adam_update(
    theta: &mut [f32],
    grad: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    c: AdamCoefficients,
) {
    dispatch!(adam_update_avx2, adam_update_generic(theta, grad, m, v, c))
}

avx2_instance!(adam_update_avx2 = adam_update_generic(theta: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32], c: AdamCoefficients));

/// Moments below this magnitude are stored as zero (see `adam_update_generic`).
const MOMENT_FLUSH: f32 = 1e-30;

#[inline(always)]
fn adam_update_generic(
    theta: &mut [f32],
    grad: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    c: AdamCoefficients,
) {
    let n = theta.len();
    let (grad, m, v) = (&grad[..n], &mut m[..n], &mut v[..n]);
    for i in 0..n {
        let g = grad[i];
        let mi = c.beta1 * m[i] + (1.0 - c.beta1) * g;
        let vi = c.beta2 * v[i] + (1.0 - c.beta2) * g * g;
        // A parameter whose gradient stays zero (a dead ReLU unit) has its
        // moments decay geometrically into subnormal floats, where rounding
        // then keeps them stuck forever and every multiply takes a slow
        // microcode path. Flushing them to zero changes the update by less
        // than lr * 1e-22 and keeps the loop at full speed.
        m[i] = if mi.abs() < MOMENT_FLUSH { 0.0 } else { mi };
        v[i] = if vi < MOMENT_FLUSH { 0.0 } else { vi };
        // lr * m_hat / (sqrt(v_hat) + eps), with m_hat's correction folded
        // into step_size and v_hat's into inv_sqrt_correction2.
        theta[i] -= c.step_size * m[i] / (v[i].sqrt() * c.inv_sqrt_correction2 + c.epsilon);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn avx2_and_plain_versions_agree_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let xs: Vec<f32> = (0..1003)
                .map(|i| ((i * 37 % 101) as f32 - 50.0) / 7.0)
                .collect();
            // SAFETY: AVX2 support was just checked.
            let fast = unsafe { sum_squares_avx2(&xs) };
            assert_eq!(fast.to_bits(), sum_squares_generic(&xs).to_bits());

            let c = AdamCoefficients {
                beta1: 0.9,
                beta2: 0.999,
                step_size: 1e-3,
                inv_sqrt_correction2: 3.0,
                epsilon: 1e-8,
            };
            let (mut t1, mut m1, mut v1) = (xs.clone(), vec![0.1; 1003], vec![0.2; 1003]);
            let (mut t2, mut m2, mut v2) = (t1.clone(), m1.clone(), v1.clone());
            let g: Vec<f32> = xs.iter().map(|x| x.sin()).collect();
            // SAFETY: as above.
            unsafe { adam_update_avx2(&mut t1, &g, &mut m1, &mut v1, c) };
            adam_update_generic(&mut t2, &g, &mut m2, &mut v2, c);
            assert_eq!((t1, m1, v1), (t2, m2, v2));

            // 121 rows: every row-block size plus a 1-row tail.
            let w = Mat::from_fn(121, 57, |i, j| ((i * 57 + j) % 23) as f32 / 23.0 - 0.5);
            let bias: Vec<f32> = (0..121).map(|i| (i % 5) as f32 / 10.0 - 0.2).collect();
            let x: Vec<f32> = (0..57)
                .map(|j| if j % 3 == 0 { 0.0 } else { j as f32 / 57.0 })
                .collect();
            let (mut y1, mut y2) = (vec![0.0; 121], vec![0.0; 121]);
            // SAFETY: as above.
            unsafe { dense_single_avx2(&w, &bias, &x, &mut y1, true) };
            dense_single_generic(&w, &bias, &x, &mut y2, true);
            assert_eq!(y1, y2);
            assert!(y1.iter().any(|&y| y > 0.0) && y1.contains(&0.0));

            // 37 targets: four chunks of eight and a tail; both Huber branches, both signs.
            for (theta, tau) in [(0.3f32, 0.1f32), (-2.0, 0.9), (5.0, 0.5)] {
                // SAFETY: as above.
                let fast = unsafe { quantile_pair_sums_avx2(&xs[..37], theta, tau, 0.7) };
                let plain = quantile_pair_sums_generic(&xs[..37], theta, tau, 0.7);
                assert_eq!(
                    (fast.0.to_bits(), fast.1.to_bits()),
                    (plain.0.to_bits(), plain.1.to_bits())
                );
            }
        }
    }

    #[test]
    fn sum_squares_handles_tails() {
        assert_eq!(sum_squares_generic(&[]), 0.0);
        assert_eq!(sum_squares_generic(&[3.0]), 9.0);
        let xs: Vec<f32> = (1..=10).map(|i| i as f32).collect();
        assert_eq!(sum_squares_generic(&xs), 385.0);
    }

    #[test]
    fn stuck_subnormal_moments_are_flushed() {
        let c = AdamCoefficients {
            beta1: 0.9,
            beta2: 0.999,
            step_size: 1e-3,
            inv_sqrt_correction2: 1.0,
            epsilon: 1e-8,
        };
        // 0.9 * (smallest subnormal) rounds back to itself: without the
        // flush it would stay subnormal forever.
        let tiny = f32::from_bits(1);
        assert_eq!(0.9 * tiny, tiny);
        let (mut theta, mut m, mut v) = ([1.0f32], [tiny], [tiny]);
        adam_update_generic(&mut theta, &[0.0], &mut m, &mut v, c);
        assert_eq!((m[0], v[0], theta[0]), (0.0, 0.0, 1.0));
    }
}

/// The sum of `term(a_i, b_i)` over two slices of one length in a fixed order: eight
/// interleaved partial sums, then the tail, so it vectorises and gives the same bits in every
/// instantiation.
#[inline(always)]
fn sum_lanes(a: &[f32], b: &[f32], term: impl Fn(f32, f32) -> f32) -> f32 {
    const LANES: usize = 8;
    let mut acc = [0.0f32; LANES];
    let (chunks_a, chunks_b) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (tail_a, tail_b) = (chunks_a.remainder(), chunks_b.remainder());
    for (ca, cb) in chunks_a.zip(chunks_b) {
        for ((acc, &x), &y) in acc.iter_mut().zip(ca).zip(cb) {
            *acc += term(x, y);
        }
    }
    let mut total = 0.0;
    for a in acc {
        total += a;
    }
    for (&x, &y) in tail_a.iter().zip(tail_b) {
        total += term(x, y);
    }
    total
}

/// The variance floor of LayerNorm.
pub(crate) const NORM_EPSILON: f32 = 1e-5;

/// LayerNorm's forward pass over the first `batch` columns of `z` (a layer's product): per
/// column, `z += bias`, `x = (z - mean z) / sqrt(var z + eps)` into `normed`, `1 / sqrt(var z +
/// eps)` into `inv_std`, and `z = relu(gain * x + shift)`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn layer_norm_forward(
    z: &mut Mat<f32>,
    bias: &[f32],
    gain: &[f32],
    shift: &[f32],
    normed: &mut Mat<f32>,
    inv_std: &mut [f32],
    batch: usize,
) {
    dispatch!(
        layer_norm_forward_avx2,
        layer_norm_forward_generic(z, bias, gain, shift, normed, inv_std, batch)
    )
}

avx2_instance!(layer_norm_forward_avx2 = layer_norm_forward_generic(z: &mut Mat<f32>, bias: &[f32], gain: &[f32], shift: &[f32], normed: &mut Mat<f32>, inv_std: &mut [f32], batch: usize));

#[inline(always)]
fn layer_norm_forward_generic(
    z: &mut Mat<f32>,
    bias: &[f32],
    gain: &[f32],
    shift: &[f32],
    normed: &mut Mat<f32>,
    inv_std: &mut [f32],
    batch: usize,
) {
    for (j, inv_std) in inv_std.iter_mut().enumerate().take(batch) {
        let z = z.col_as_slice_mut(j);
        let n = z.len();
        let (bias, gain, shift) = (&bias[..n], &gain[..n], &shift[..n]);
        for (z, &b) in z.iter_mut().zip(bias) {
            *z += b;
        }
        let mean = sum_lanes(z, z, |z, _| z) / n as f32;
        let var = sum_lanes(z, z, |z, _| (z - mean) * (z - mean)) / n as f32;
        let inv = 1.0 / (var + NORM_EPSILON).sqrt();
        *inv_std = inv;
        let x = &mut normed.col_as_slice_mut(j)[..n];
        for (((z, x), &g), &s) in z.iter_mut().zip(x.iter_mut()).zip(gain).zip(shift) {
            *x = (*z - mean) * inv;
            *z = relu(g * *x + s);
        }
    }
}

/// LayerNorm's backward pass over the first `batch` columns: `d` holds dL/d(relu output) and
/// becomes dL/dz; `act` is the layer's output, `normed` and `inv_std` what the forward pass kept.
/// Adds each column's dL/d(gain) and dL/d(shift) into `d_gain`, `d_shift`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn layer_norm_backward(
    d: &mut Mat<f32>,
    act: &Mat<f32>,
    normed: &Mat<f32>,
    inv_std: &[f32],
    gain: &[f32],
    d_gain: &mut [f32],
    d_shift: &mut [f32],
    batch: usize,
) {
    dispatch!(
        layer_norm_backward_avx2,
        layer_norm_backward_generic(d, act, normed, inv_std, gain, d_gain, d_shift, batch)
    )
}

avx2_instance!(layer_norm_backward_avx2 = layer_norm_backward_generic(d: &mut Mat<f32>, act: &Mat<f32>, normed: &Mat<f32>, inv_std: &[f32], gain: &[f32], d_gain: &mut [f32], d_shift: &mut [f32], batch: usize));

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn layer_norm_backward_generic(
    d: &mut Mat<f32>,
    act: &Mat<f32>,
    normed: &Mat<f32>,
    inv_std: &[f32],
    gain: &[f32],
    d_gain: &mut [f32],
    d_shift: &mut [f32],
    batch: usize,
) {
    for (j, &inv) in inv_std.iter().enumerate().take(batch) {
        let d = d.col_as_slice_mut(j);
        let n = d.len();
        let (act, x) = (&act.col_as_slice(j)[..n], &normed.col_as_slice(j)[..n]);
        let (gain, d_gain, d_shift) = (&gain[..n], &mut d_gain[..n], &mut d_shift[..n]);
        for (((((d, &a), &x), &g), dg), ds) in d
            .iter_mut()
            .zip(act)
            .zip(x)
            .zip(gain)
            .zip(d_gain.iter_mut())
            .zip(d_shift.iter_mut())
        {
            // relu'(y) = [y > 0] = [relu(y) > 0]
            let dy = if a > 0.0 { *d } else { 0.0 };
            *dg += dy * x;
            *ds += dy;
            *d = g * dy;
        }
        let mean_dx = sum_lanes(d, d, |d, _| d) / n as f32;
        let mean_dx_x = sum_lanes(d, x, |d, x| d * x) / n as f32;
        for (d, &x) in d.iter_mut().zip(x) {
            *d = inv * (*d - mean_dx - x * mean_dx_x);
        }
    }
}
