use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn rand_input(rows: usize, cols: usize, rng: &mut impl Rng) -> Mat<f32> {
    Mat::from_fn(rows, cols, |_, _| rng.random_range(-1.0f32..1.0))
}

/// 0.5 * sum of squared outputs minus targets, divided by the batch,
/// computed in f64 from the f32 outputs.
fn mse_loss(out: MatRef<'_, f32>, target: &Mat<f32>) -> f64 {
    let mut sum = 0.0;
    for j in 0..out.ncols() {
        for i in 0..out.nrows() {
            let d = f64::from(out[(i, j)]) - f64::from(target[(i, j)]);
            sum += 0.5 * d * d;
        }
    }
    sum / out.ncols() as f64
}

fn relu_masks(ws: &Workspace, n_layers: usize) -> Vec<bool> {
    let mut masks = Vec::new();
    for k in 1..n_layers {
        let a = ws.activation(k);
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                masks.push(a[(i, j)] > 0.0);
            }
        }
    }
    masks
}

/// Finite-difference check of every weight and bias of every layer.
///
/// Why f32 with eps = 1e-2 is sound here: while no ReLU changes state,
/// the output is an affine function of any *single* parameter (the
/// layers after it are a fixed linear map, those before it feed it a
/// fixed input), so the MSE loss is exactly quadratic in it and the
/// central difference has no truncation error at all. The only error is
/// f32 rounding of the loss, ~1e-7 relative on L ~ 1 divided by 2 eps,
/// i.e. a few 1e-6 absolute. The test asserts that no ReLU flips under
/// any perturbation (so there is no kink within eps), and that each
/// tensor has a non-trivial gradient so no check is vacuous. The
/// tolerance 2e-4 + 1e-3 |g| leaves ~50x margin over the rounding error
/// yet catches any real mistake (a wrong transpose, mask or batch
/// factor shifts gradients by O(|g|)).
#[test]
fn gradient_matches_finite_differences_for_every_tensor() {
    let sizes = [3, 4, 4, 2];
    let batch = 3;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut mlp = Mlp::new(&sizes, &mut rng).unwrap();
    // Non-zero biases so their gradients matter too.
    for l in 0..mlp.n_layers() {
        for b in mlp.bias_mut(l) {
            *b = rng.random_range(-0.3..0.3);
        }
    }
    let input = rand_input(3, batch, &mut rng);
    let target = rand_input(2, batch, &mut rng);

    let mut ws = Workspace::new(&mlp, batch);
    let mut grads = Gradients::new(&mlp);
    mlp.forward(input.as_ref(), &mut ws);
    let base_masks = relu_masks(&ws, mlp.n_layers());
    // dL/dout = (out - target) / batch for L = 0.5 mean-over-batch SSE.
    let d_out = Mat::from_fn(2, batch, |i, j| {
        (ws.output()[(i, j)] - target[(i, j)]) / batch as f32
    });
    mlp.backward(&mut ws, d_out.as_ref(), &mut grads);

    let eps = 1e-2f32;
    let mut max_err = 0.0f64;
    let mut checked = 0;
    let fd_loss = |mlp: &Mlp, ws: &mut Workspace| {
        mlp.forward(input.as_ref(), ws);
        assert_eq!(
            relu_masks(ws, mlp.n_layers()),
            base_masks,
            "a ReLU flipped within eps: pick another seed"
        );
        mse_loss(ws.output(), &target)
    };
    let mut check = |analytic: f32, numeric: f64, what: &str| {
        let err = (numeric - f64::from(analytic)).abs();
        let tol = 2e-4 + 1e-3 * f64::from(analytic.abs());
        assert!(err <= tol, "{what}: analytic {analytic}, numeric {numeric}");
        max_err = max_err.max(err);
        checked += 1;
    };

    for l in 0..mlp.n_layers() {
        let (rows, cols) = (mlp.weight(l).nrows(), mlp.weight(l).ncols());
        assert!(grads.weight(l).norm_l2() > 1e-3, "weight grad {l} vacuous");
        assert!(
            grads.bias(l).iter().any(|g| g.abs() > 1e-3),
            "bias grad {l} vacuous"
        );
        for i in 0..rows {
            for j in 0..cols {
                let orig = mlp.weight(l)[(i, j)];
                mlp.weight_mut(l)[(i, j)] = orig + eps;
                let up = fd_loss(&mlp, &mut ws);
                mlp.weight_mut(l)[(i, j)] = orig - eps;
                let down = fd_loss(&mlp, &mut ws);
                mlp.weight_mut(l)[(i, j)] = orig;
                let numeric = (up - down) / (2.0 * f64::from(eps));
                check(grads.weight(l)[(i, j)], numeric, &format!("W{l}[{i},{j}]"));
            }
            let orig = mlp.bias(l)[i];
            mlp.bias_mut(l)[i] = orig + eps;
            let up = fd_loss(&mlp, &mut ws);
            mlp.bias_mut(l)[i] = orig - eps;
            let down = fd_loss(&mlp, &mut ws);
            mlp.bias_mut(l)[i] = orig;
            let numeric = (up - down) / (2.0 * f64::from(eps));
            check(grads.bias(l)[i], numeric, &format!("b{l}[{i}]"));
        }
    }
    assert_eq!(checked, param_count(&sizes));
    eprintln!("max |analytic - numeric| = {max_err:e} over {checked} parameters");
}

#[test]
fn forward_matches_hand_computation() {
    // 2 -> 2 (ReLU) -> 1.
    let mut mlp = Mlp::zeros(&[2, 2, 1]).unwrap();
    // W0 = [[1, -1], [2, 0.5]], b0 = [0.5, -1]
    mlp.weight_mut(0)[(0, 0)] = 1.0;
    mlp.weight_mut(0)[(0, 1)] = -1.0;
    mlp.weight_mut(0)[(1, 0)] = 2.0;
    mlp.weight_mut(0)[(1, 1)] = 0.5;
    mlp.bias_mut(0).copy_from_slice(&[0.5, -1.0]);
    // W1 = [[3, -2]], b1 = [0.25]
    mlp.weight_mut(1)[(0, 0)] = 3.0;
    mlp.weight_mut(1)[(0, 1)] = -2.0;
    mlp.bias_mut(1)[0] = 0.25;

    // x = (1, 2): z0 = (1 - 2 + 0.5, 2 + 1 - 1) = (-0.5, 2) -> a = (0, 2)
    //   out = 3*0 - 2*2 + 0.25 = -3.75
    // x = (2, -1): z0 = (2 + 1 + 0.5, 4 - 0.5 - 1) = (3.5, 2.5)
    //   out = 10.5 - 5 + 0.25 = 5.75
    let input = Mat::from_fn(2, 2, |i, j| [[1.0, 2.0], [2.0, -1.0]][j][i]);
    let mut ws = Workspace::new(&mlp, 4);
    mlp.forward(input.as_ref(), &mut ws);
    assert_eq!(ws.batch(), 2);
    assert_eq!(ws.output()[(0, 0)], -3.75);
    assert_eq!(ws.output()[(0, 1)], 5.75);
    assert_eq!(ws.activation(1)[(0, 0)], 0.0);
    assert_eq!(ws.activation(1)[(1, 0)], 2.0);

    let mut single = SingleWorkspace::new(&mlp);
    let mut q = [0.0];
    mlp.q_values(&[1.0, 2.0], &mut single, &mut q);
    assert_eq!(q, [-3.75]);
    mlp.q_values(&[2.0, -1.0], &mut single, &mut q);
    assert_eq!(q, [5.75]);
}

#[test]
fn single_path_agrees_with_batched_forward() {
    // The second shape exercises every row-block size of the single
    // path: 120 = 64 + 32 + 16 + 8, 57 = 32 + 16 + 8 + 1.
    for sizes in [[20, 64, 64, 5], [7, 120, 57, 3]] {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut mlp = Mlp::new(&sizes, &mut rng).unwrap();
        for l in 0..mlp.n_layers() {
            for b in mlp.bias_mut(l) {
                *b = rng.random_range(-0.5..0.5);
            }
        }
        let n_in = sizes[0];
        let n_out = sizes[3];
        let input = rand_input(n_in, 16, &mut rng);
        let mut ws = Workspace::new(&mlp, 16);
        mlp.forward(input.as_ref(), &mut ws);
        let mut single = SingleWorkspace::new(&mlp);
        let mut q = vec![0.0; n_out];
        for j in 0..16 {
            let obs: Vec<f32> = (0..n_in).map(|i| input[(i, j)]).collect();
            mlp.q_values(&obs, &mut single, &mut q);
            for (a, &single_q) in q.iter().enumerate() {
                let batched = ws.output()[(a, j)];
                assert!((single_q - batched).abs() <= 1e-5 * (1.0 + batched.abs()));
            }
            let greedy = mlp.argmax(&obs, &mut single);
            assert_eq!(greedy, argmax(&q));
        }
    }
}

/// Whether the storage rows between `nrows` and the next multiple of 16
/// are zero in every column.
fn padding_is_zero(m: &Mat<f32>) -> bool {
    let padded = m.nrows().next_multiple_of(16);
    let stride = m.col_stride() as usize;
    assert!(stride >= padded, "faer padding is narrower than assumed");
    (0..m.ncols()).all(|j| {
        (m.nrows()..padded).all(|i| {
            // SAFETY: `i < stride`, so the element lies inside column j's
            // allocation; padded_zeros initialised it.
            unsafe { *m.as_ptr().add(j * stride + i) == 0.0 }
        })
    })
}

#[test]
fn storage_padding_stays_zero() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mlp = Mlp::new(&[20, 50, 5], &mut rng).unwrap();
    let mut target = mlp.clone();
    target.polyak_from(&mlp, 0.5);
    let ws = Workspace::new(&mlp, 7);
    for m in mlp.weights.iter().chain(&target.weights) {
        assert!(padding_is_zero(m));
    }
    for m in ws.acts.iter().chain(&ws.deltas).chain([&ws.d_output]) {
        assert!(padding_is_zero(m));
    }
}

#[test]
fn argmax_prefers_first_of_ties_and_skips_nan() {
    assert_eq!(argmax(&[1.0, 3.0, 3.0, -1.0]), 1);
    assert_eq!(argmax(&[f32::NAN, 2.0, 1.0]), 1);
    assert_eq!(argmax(&[-5.0]), 0);
}

#[test]
fn copy_and_polyak_sync() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let online = Mlp::new(&[4, 8, 3], &mut rng).unwrap();
    let original = Mlp::new(&[4, 8, 3], &mut rng).unwrap();
    let mut target = original.clone();

    target.polyak_from(&online, 0.25);
    for l in 0..2 {
        let (w, ow, tw) = (original.weight(l), online.weight(l), target.weight(l));
        for i in 0..w.nrows() {
            for j in 0..w.ncols() {
                let want = 0.25 * ow[(i, j)] + 0.75 * w[(i, j)];
                assert!((tw[(i, j)] - want).abs() <= 1e-6);
            }
        }
        for ((&b, &ob), &tb) in original
            .bias(l)
            .iter()
            .zip(online.bias(l))
            .zip(target.bias(l))
        {
            assert!((tb - (0.25 * ob + 0.75 * b)).abs() <= 1e-6);
        }
    }

    let mut untouched = original.clone();
    untouched.polyak_from(&online, 0.0);
    assert_eq!(untouched, original);

    target.copy_from(&online);
    assert_eq!(target, online);
}

#[test]
fn flat_and_snapshot_roundtrip_give_identical_outputs() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut mlp = Mlp::new(&[6, 10, 7, 3], &mut rng).unwrap();
    for l in 0..mlp.n_layers() {
        for b in mlp.bias_mut(l) {
            *b = rng.random_range(-1.0..1.0);
        }
    }
    let mut flat = Vec::new();
    mlp.to_flat(&mut flat);
    assert_eq!(flat.len(), mlp.n_params());
    assert_eq!(flat.len(), 6 * 10 + 10 + 10 * 7 + 7 + 7 * 3 + 3);
    // Column-major order: the second value is W0[1, 0].
    assert_eq!(flat[1], mlp.weight(0)[(1, 0)]);
    let from_flat = Mlp::from_flat(&[6, 10, 7, 3], &flat).unwrap();

    let json = serde_json::to_string(&mlp.to_params()).unwrap();
    let params: MlpParams = serde_json::from_str(&json).unwrap();
    let from_snapshot = Mlp::try_from(&params).unwrap();

    let input = rand_input(6, 5, &mut rng);
    let mut ws = Workspace::new(&mlp, 5);
    mlp.forward(input.as_ref(), &mut ws);
    let want = ws.output().to_owned();
    for copy in [&from_flat, &from_snapshot] {
        assert_eq!(copy, &mlp);
        copy.forward(input.as_ref(), &mut ws);
        assert_eq!(ws.output().to_owned(), want);
    }
}

#[test]
fn bad_shapes_are_reported() {
    assert_eq!(
        Mlp::zeros(&[3]).unwrap_err(),
        MlpError::TooFewLayers { got: 1 }
    );
    assert_eq!(
        Mlp::zeros(&[3, 0, 2]).unwrap_err(),
        MlpError::ZeroWidth { index: 1 }
    );
    assert_eq!(
        Mlp::from_flat(&[2, 2], &[0.0; 5]).unwrap_err(),
        MlpError::FlatLength {
            expected: 6,
            got: 5
        }
    );
    let mut params = Mlp::zeros(&[2, 3, 1]).unwrap().to_params();
    params.biases[1].push(0.0);
    assert_eq!(
        Mlp::from_params(&params).unwrap_err(),
        MlpError::TensorLength {
            what: "bias",
            layer: 1,
            expected: 1,
            got: 2
        }
    );
    let mut params = Mlp::zeros(&[2, 3, 1]).unwrap().to_params();
    params.weights[1][2] = f32::INFINITY;
    assert_eq!(
        Mlp::from_params(&params).unwrap_err(),
        MlpError::NonFinite {
            what: "weight",
            layer: 1,
            value: "inf".into()
        }
    );
    params.weights[1][2] = 0.5;
    params.biases[0][1] = f32::NAN;
    assert_eq!(
        Mlp::from_params(&params).unwrap_err().to_string(),
        "bias tensor of layer 0 holds NaN, parameters must be finite"
    );
}

#[test]
fn gradient_norm_and_clipping() {
    let mlp = Mlp::zeros(&[2, 1]).unwrap();
    let mut grads = Gradients::new(&mlp);
    grads.weights[0][(0, 0)] = 3.0;
    grads.weights[0][(0, 1)] = 0.0;
    grads.biases[0][0] = 4.0;
    assert_eq!(grads.global_norm(), 5.0);

    // Below the limit: untouched.
    assert_eq!(grads.clip_global_norm(10.0), 5.0);
    assert_eq!(grads.biases[0][0], 4.0);

    // Above: scaled to norm 1, direction kept.
    assert_eq!(grads.clip_global_norm(1.0), 5.0);
    assert!((grads.global_norm() - 1.0).abs() < 1e-5);
    assert!((grads.weights[0][(0, 0)] - 0.6).abs() < 1e-5);
    assert!((grads.biases[0][0] - 0.8).abs() < 1e-5);
}

#[test]
fn init_is_seeded_and_bounded() {
    let a = Mlp::new(&[20, 64, 5], &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let b = Mlp::new(&[20, 64, 5], &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let c = Mlp::new(&[20, 64, 5], &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    let bound = (6.0f32 / 20.0).sqrt();
    let w = a.weight(0);
    let max = (0..64)
        .flat_map(|i| (0..20).map(move |j| w[(i, j)].abs()))
        .fold(0.0f32, f32::max);
    assert!(max <= bound && max > 0.9 * bound);
    assert!(a.bias(0).iter().all(|&b| b == 0.0));
}
