use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

// Wilson references: scipy.stats.binomtest(k, n).proportion_ci(0.95, "wilson").
#[test]
fn wilson_matches_scipy_reference() {
    let cases = [
        (8, 10, 0.4901624715366418, 0.9433178485456248),
        (0, 10, 0.0, 0.27753279986288926),
        (10, 10, 0.7224672001371109, 1.0),
        (1, 3, 0.06149194472039626, 0.7923403991979523),
        (37, 50, 0.6044684273515115, 0.8412847250644762),
    ];
    for (k, n, lo, hi) in cases {
        let (l, h) = wilson_interval(k, n, Z_95);
        assert!(close(l, lo, 1e-12), "{k}/{n}: low {l} vs {lo}");
        assert!(close(h, hi, 1e-12), "{k}/{n}: high {h} vs {hi}");
    }
}

#[test]
fn wilson_hand_computed_8_of_10() {
    // By hand: z² = 3.841459, centre = (0.8 + 0.1920729)/1.3841459 = 0.716740,
    // half = 1.959964/1.3841459 · sqrt(0.016 + 0.0096036) = 0.226578.
    let (l, h) = wilson_interval(8, 10, Z_95);
    assert!(close(l, 0.716740 - 0.226578, 1e-5));
    assert!(close(h, 0.716740 + 0.226578, 1e-5));
}

#[test]
fn wilson_edge_cases() {
    assert_eq!(wilson_interval(0, 0, Z_95), (0.0, 1.0));
    let (l, h) = wilson_interval(0, 10, Z_95);
    assert_eq!(l, 0.0);
    assert!(h > 0.0 && h < 1.0);
    let (l, h) = wilson_interval(10, 10, Z_95);
    assert!(l > 0.0 && l < 1.0);
    assert_eq!(h, 1.0);
    // z = 0 degenerates to the point estimate.
    let (l, h) = wilson_interval(3, 4, 0.0);
    assert!(close(l, 0.75, 1e-15) && close(h, 0.75, 1e-15));
}

#[test]
#[should_panic(expected = "exceed trials")]
fn wilson_rejects_more_successes_than_trials() {
    wilson_interval(11, 10, Z_95);
}

// IQM references: scipy.stats.trim_mean(x, 0.25).
#[test]
fn iqm_matches_scipy_trim_mean() {
    let cases: [(&[f64], f64); 7] = [
        (&[4.0, 1.0, 3.0, 2.0], 2.5),
        (&[8.0, -1.0, 3.5, 2.0, 10.0, 0.5, 7.0, 4.0], 4.125),
        (
            &[0.3, 9.0, 1.5, 2.5, -4.0, 6.0, 6.0, 0.1, 3.3, 100.0],
            3.266666666666667,
        ),
        (&[5.0, 1.0, 2.0, 4.0, 3.0], 3.0),
        (&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 70.0], 4.0),
        (&[1.0, 2.0, 9.0], 4.0),
        (&[42.0], 42.0),
    ];
    for (x, want) in cases {
        let got = iqm(x);
        assert!(close(got, want, 1e-12), "iqm({x:?}) = {got}, want {want}");
    }
}

#[test]
fn iqm_n10_cuts_two_from_each_end() {
    // Sorted: -4, 0.1 | 0.3, 1.5, 2.5, 3.3, 6, 6 | 9, 100 → 19.6 / 6.
    let x = [0.3, 9.0, 1.5, 2.5, -4.0, 6.0, 6.0, 0.1, 3.3, 100.0];
    assert!(close(iqm(&x), 19.6 / 6.0, 1e-12));
}

#[test]
fn iqm_empty_is_nan() {
    assert!(iqm(&[]).is_nan());
}

#[test]
fn mean_and_std_basic() {
    let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
    assert_eq!(mean(&x), 5.0);
    // Σ(x − 5)² = 32, /7.
    assert!(close(sample_std(&x), (32.0f64 / 7.0).sqrt(), 1e-12));
    assert!(mean(&[]).is_nan());
    assert!(sample_std(&[1.0]).is_nan());
    assert_eq!(sample_std(&[3.0, 3.0, 3.0]), 0.0);
}

// References: scipy.stats.t.ppf(0.975, df).
#[test]
fn t_critical_matches_scipy() {
    let cases = [
        (1, 12.706204736174694),
        (2, 4.302652729749462),
        (5, 2.5705818356363146),
        (10, 2.228138851986274),
        (30, 2.0422724563012378),
        (31, 2.039513446396408),
        (40, 2.021075390306273),
        (60, 2.0002978220142604),
        (100, 1.9839715185235518),
        (1000, 1.9623390808264083),
    ];
    for (df, want) in cases {
        let got = t_critical_975(df);
        assert!(close(got, want, 1e-7), "df {df}: {got} vs {want}");
    }
    assert!(t_critical_975(0).is_nan());
    assert!(close(t_critical_975(u64::MAX), Z_95, 1e-12));
}

#[test]
fn mean_ci95_uses_student_t() {
    let x = [1.0, 2.0, 3.0, 4.0, 5.0];
    let (m, l, h) = mean_ci95(&x);
    // s = sqrt(2.5), t_{0.975,4} = 2.7764451051977934.
    let half = 2.7764451051977934 * 2.5f64.sqrt() / 5.0f64.sqrt();
    assert_eq!(m, 3.0);
    assert!(close(l, 3.0 - half, 1e-12) && close(h, 3.0 + half, 1e-12));

    let (m, l, h) = mean_ci95(&[0.7]);
    assert_eq!(m, 0.7);
    assert!(l.is_nan() && h.is_nan());
    let (m, l, h) = mean_ci95(&[]);
    assert!(m.is_nan() && l.is_nan() && h.is_nan());
    assert_eq!(mean_ci95(&[0.5; 4]), (0.5, 0.5, 0.5));
}

#[test]
fn rolling_mean_uses_available_prefix() {
    let x = [1.0, 2.0, 3.0, 4.0, 5.0];
    assert_eq!(rolling_mean(&x, 3), vec![1.0, 1.5, 2.0, 3.0, 4.0]);
    assert_eq!(rolling_mean(&x, 1), x.to_vec());
    assert_eq!(rolling_mean(&x, 10), vec![1.0, 1.5, 2.0, 2.5, 3.0]);
    assert!(rolling_mean(&[], 3).is_empty());
    let maxes = rolling_window(&[3.0, 1.0, 2.0, 0.0], 2, |w| {
        w.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    });
    assert_eq!(maxes, vec![3.0, 3.0, 2.0, 2.0]);
}

#[test]
#[should_panic(expected = "window must be at least 1")]
fn rolling_window_rejects_zero() {
    rolling_mean(&[1.0], 0);
}

// References: np.percentile(v, 100·q) with the default linear method.
#[test]
fn quantile_matches_numpy_linear() {
    let mut v = vec![0.1, 0.5, 0.2, 0.9, 0.7, 0.3, 0.35, 0.8];
    v.sort_by(f64::total_cmp);
    let cases = [
        (0.025, 0.11750000000000001),
        (0.975, 0.8825000000000001),
        (0.0, 0.1),
        (1.0, 0.9),
        (0.5, 0.425),
        (0.333, 0.31654999999999994),
    ];
    for (q, want) in cases {
        let got = quantile_sorted(&v, q);
        assert!(close(got, want, 1e-12), "q {q}: {got} vs {want}");
    }
    assert!(quantile_sorted(&[], 0.5).is_nan());
    assert_eq!(quantile_sorted(&[2.0], 0.3), 2.0);
}

fn example_tasks() -> Vec<Vec<f64>> {
    vec![
        vec![0.1, 0.4, 0.35, 0.8, 0.9, 0.2, 0.55, 0.6, 0.45, 0.7],
        vec![0.0, 0.05, 0.1, 0.0, 0.2, 0.15, 0.3, 0.05, 0.1, 0.25],
        vec![0.9, 0.95, 1.0, 0.85, 0.8, 1.0, 0.9, 0.75, 0.95, 0.99],
    ]
}

#[test]
fn bootstrap_ci_contains_point_estimate() {
    let scores = example_tasks();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for stat in [iqm as fn(&[f64]) -> f64, mean] {
        let (p, l, h) = stratified_bootstrap_ci(&scores, stat, 2000, 0.95, &mut rng);
        assert!(l < p && p < h, "{l} < {p} < {h}");
    }
}

// Reference: rliable 1.2.0 `get_interval_estimates` on the same scores (as a
// runs × tasks matrix), reps = 50 000, several numpy seeds:
// IQM 0.515625 [0.41875, 0.6063..0.6094]; mean 0.511333 [0.45467..0.45499,
// 0.56767..0.56833]. Different RNGs, so only Monte-Carlo agreement is expected.
#[test]
fn bootstrap_ci_agrees_with_rliable() {
    let scores = example_tasks();
    let mut rng = ChaCha8Rng::seed_from_u64(2021);
    let (p, l, h) = stratified_bootstrap_ci(&scores, iqm, 20_000, 0.95, &mut rng);
    assert!(close(p, 0.515625, 1e-12));
    assert!(close(l, 0.41875, 0.01), "iqm low {l}");
    assert!(close(h, 0.6078, 0.01), "iqm high {h}");
    let (p, l, h) = stratified_bootstrap_ci(&scores, mean, 20_000, 0.95, &mut rng);
    assert!(close(p, 0.5113333333333333, 1e-12));
    assert!(close(l, 0.4548, 0.01), "mean low {l}");
    assert!(close(h, 0.5680, 0.01), "mean high {h}");
}

#[test]
fn bootstrap_constant_data_gives_zero_width() {
    let scores = vec![vec![0.3; 5], vec![0.3; 7]];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for stat in [iqm as fn(&[f64]) -> f64, mean] {
        let (p, l, h) = stratified_bootstrap_ci(&scores, stat, 500, 0.95, &mut rng);
        // Every replicate is the same multiset, so the bounds equal the point
        // exactly (even though summing 0.3 twelve times is not exactly 3.6).
        assert!(close(p, 0.3, 1e-12));
        assert_eq!((l, h), (p, p));
    }
}

#[test]
fn bootstrap_is_deterministic_for_a_seed() {
    let scores = example_tasks();
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        stratified_bootstrap_ci(&scores, iqm, 1000, 0.95, &mut rng)
    };
    assert_eq!(run(42), run(42));
    assert_ne!(run(42), run(43));
}

#[test]
fn bootstrap_never_mixes_tasks() {
    // Task 0 is all zeros, task 1 all ones, equal run counts. A resample
    // that stays within tasks always has exactly 6 zeros and 6 ones, so its
    // mean is exactly 0.5; any mixing would move some replicates off 0.5.
    let scores = vec![vec![0.0; 6], vec![1.0; 6]];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let reps = stratified_bootstrap_samples(&scores, mean, 5000, &mut rng);
    assert_eq!(reps.len(), 5000);
    assert!(reps.iter().all(|&m| m == 0.5));
    let (p, l, h) = stratified_bootstrap_ci(&scores, mean, 5000, 0.95, &mut rng);
    assert_eq!((p, l, h), (0.5, 0.5, 0.5));
}

#[test]
fn bootstrap_degenerate_inputs() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let (p, l, h) = stratified_bootstrap_ci(&[], mean, 100, 0.95, &mut rng);
    assert!(p.is_nan() && l.is_nan() && h.is_nan());
    let (p, l, h) = stratified_bootstrap_ci(&[vec![1.0, 2.0]], mean, 0, 0.95, &mut rng);
    assert_eq!(p, 1.5);
    assert!(l.is_nan() && h.is_nan());
    // An empty task is ignored rather than breaking the resample.
    let (p, l, h) = stratified_bootstrap_ci(&[vec![], vec![2.0, 2.0]], mean, 100, 0.95, &mut rng);
    assert_eq!((p, l, h), (2.0, 2.0, 2.0));
}

#[test]
#[should_panic(expected = "must be in (0, 1)")]
fn bootstrap_rejects_bad_confidence() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    stratified_bootstrap_ci(&[vec![1.0]], mean, 10, 1.5, &mut rng);
}
