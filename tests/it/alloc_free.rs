//! The DQN hot paths allocate nothing: 200 full updates at batch 64 on a
//! [20, 64, 64, 5] network, 1000 greedy single-observation actions, 200
//! replay samples and 20 updates of a [20, 256, 256, 5] network run under a
//! counting global allocator.

use crate::support::counting_alloc;

use counting_alloc::count_allocations;
use evasion::learn::dqn::loss::{td_loss, td_targets, TdLoss};
use evasion::learn::dqn::replay::{Batch, ReplayBuffer};
use evasion::learn::nn::adam::{Adam, AdamConfig};
use evasion::learn::nn::mlp::{Gradients, Mlp, SingleWorkspace, Workspace};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIZES: [usize; 4] = [20, 64, 64, 5];
const WIDE: [usize; 4] = [20, 256, 256, 5];
const BATCH: usize = 64;

/// Everything a DQN learner allocates up front.
struct Learner {
    online: Mlp,
    target: Mlp,
    ws: Workspace,
    target_ws: Workspace,
    single: SingleWorkspace,
    grads: Gradients,
    adam: Adam,
    d_q: Mat<f32>,
    targets: Vec<f32>,
    replay: ReplayBuffer,
    batch: Batch,
    rng: ChaCha8Rng,
}

impl Learner {
    fn new(sizes: &[usize]) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let online = Mlp::new(sizes, &mut rng).unwrap();
        let target = online.clone();
        let mut replay = ReplayBuffer::new(1000, SIZES[0]);
        let mut obs = [0.0f32; 20];
        let mut next = [0.0f32; 20];
        for _ in 0..500 {
            obs.iter_mut()
                .for_each(|x| *x = rng.random_range(-1.0..1.0));
            next.iter_mut()
                .for_each(|x| *x = rng.random_range(-1.0..1.0));
            let action = rng.random_range(0..5);
            let reward = rng.random_range(-1.0..1.0);
            replay.push(&obs, action, reward, &next, rng.random_bool(0.05));
        }
        Self {
            ws: Workspace::new(&online, BATCH),
            target_ws: Workspace::new(&target, BATCH),
            single: SingleWorkspace::new(&online),
            grads: Gradients::new(&online),
            adam: Adam::new(&online, AdamConfig::default()),
            d_q: Mat::zeros(online.n_outputs(), BATCH),
            targets: vec![0.0; BATCH],
            batch: Batch::new(SIZES[0], BATCH),
            online,
            target,
            replay,
            rng,
        }
    }

    /// One DQN update: sample, targets from the target net (eq. 14), loss,
    /// backward, clip, Adam, soft target sync.
    fn update(&mut self) -> f32 {
        self.replay
            .sample_into(&mut self.rng, BATCH, &mut self.batch);
        self.target
            .forward(self.batch.next_obs(), &mut self.target_ws);
        td_targets(
            self.target_ws.output(),
            None,
            self.batch.rewards(),
            self.batch.terminated(),
            0.9,
            &mut self.targets,
        );
        self.online.forward(self.batch.obs(), &mut self.ws);
        let loss = td_loss(
            TdLoss::Huber,
            self.ws.output(),
            self.batch.actions(),
            &self.targets,
            self.d_q.as_mut(),
        );
        self.online
            .backward(&mut self.ws, self.d_q.as_ref(), &mut self.grads);
        self.grads.clip_global_norm(10.0);
        self.adam.step(&mut self.online, &self.grads);
        self.target.polyak_from(&self.online, 0.005);
        loss
    }
}

#[test]
fn dqn_hot_paths_do_not_allocate() {
    let mut learner = Learner::new(&SIZES);
    let mut wide = Learner::new(&WIDE);

    // faer's x86 GEMM backend (private-gemm-x86) packs operands into a
    // per-thread `thread_local!` buffer that the first product above nano-gemm
    // size (16x16x16) on each thread creates. Priming it with one bare faer
    // product, not a DQN update, means that the window below includes the
    // very first update: nothing of ours allocates, ever.
    let (a, b, mut c) = (
        Mat::<f32>::zeros(32, 32),
        Mat::<f32>::zeros(32, 32),
        Mat::<f32>::zeros(32, 32),
    );
    let priming = count_allocations(|| {
        matmul(
            c.as_mut(),
            Accum::Replace,
            a.as_ref(),
            b.as_ref(),
            1.0,
            Par::Seq,
        );
    });
    eprintln!("priming faer's GEMM on this thread allocated {priming} time(s)");
    assert!(
        priming <= 1,
        "faer's one-time per-thread buffer is a single allocation"
    );

    let mut losses = [0.0f32; 200];
    let mut greedy_sum = 0usize;
    let mut obs = [0.0f32; 20];
    let mut q = [0.0f32; 5];
    let allocations = count_allocations(|| {
        for loss in &mut losses {
            *loss = learner.update();
        }
        for k in 0..1000 {
            for (i, x) in obs.iter_mut().enumerate() {
                *x = ((k * 31 + i * 7) % 17) as f32 / 8.0 - 1.0;
            }
            greedy_sum += learner.online.argmax(&obs, &mut learner.single);
            learner.online.q_values(&obs, &mut learner.single, &mut q);
        }
        for _ in 0..200 {
            learner
                .replay
                .sample_into(&mut learner.rng, BATCH, &mut learner.batch);
        }
        learner.target.copy_from(&learner.online);
        for _ in 0..20 {
            wide.update();
        }
    });
    assert_eq!(allocations, 0, "hot paths allocated {allocations} time(s)");

    // The work really happened (guards against the window being optimised away).
    assert!(losses.iter().all(|l| l.is_finite() && *l > 0.0));
    assert!(greedy_sum > 0);
    assert!(q.iter().all(|v| v.is_finite()));
    assert_eq!(learner.adam.step_count(), 200);
}

#[test]
fn counter_sees_allocations() {
    // Guards the guard: a counter that never counts would pass the test above.
    let n = count_allocations(|| {
        std::hint::black_box(Vec::<u8>::with_capacity(8));
    });
    assert_eq!(n, 1);
}
