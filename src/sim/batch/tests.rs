use super::*;
use crate::sim::Env;

struct Buffers {
    obs: Vec<f32>,
    rew: Vec<f64>,
    term: Vec<bool>,
    trunc: Vec<bool>,
    outcome: Vec<u8>,
}

impl Buffers {
    fn new(n: usize, size: usize) -> Self {
        Buffers {
            obs: vec![0.0; n * size],
            rew: vec![0.0; n],
            term: vec![false; n],
            trunc: vec![false; n],
            outcome: vec![0; n],
        }
    }
    fn out(&mut self) -> BatchOutput<'_> {
        BatchOutput {
            observations: &mut self.obs,
            rewards: &mut self.rew,
            terminated: &mut self.term,
            truncated: &mut self.trunc,
            outcomes: &mut self.outcome,
        }
    }
}

fn action(t: usize, i: usize) -> Action {
    Action::from_index((t * 7 + i * 3 + t / 11) % 5)
}

/// Env i of the batch equals a lone Env fed the stream's seeds, across autoresets.
#[test]
fn each_env_is_a_lone_env_on_its_seed_stream() {
    let s = Scenario::load("slow-3").unwrap();
    let n = 5;
    let mut batch = BatchEnv::new(&s, n, 1);
    let size = batch.observation_size();
    let mut b = Buffers::new(n, size);
    let seeds: Vec<u64> = (0..n as u64).map(|i| 40 + i).collect();
    batch.reset(&seeds, &mut b.obs);
    let mut lone: Vec<Env> = (0..n).map(|_| Env::new(&s)).collect();
    let mut episodes = vec![0u64; n];
    let mut pending_reset = vec![false; n];
    for (i, e) in lone.iter_mut().enumerate() {
        e.reset(seeds[i]);
    }
    let mut expect = vec![0.0f32; size];
    let mut ends = 0;
    for t in 0..1500 {
        let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
        batch.step(&actions, b.out());
        for i in 0..n {
            if pending_reset[i] {
                episodes[i] += 1;
                lone[i].reset(stream_episode_seed(seeds[i], episodes[i]));
                pending_reset[i] = false;
                assert_eq!(b.rew[i], 0.0);
                assert!(!b.term[i]);
            } else {
                let r = lone[i].step(actions[i]);
                assert_eq!(b.rew[i], r.reward.total, "env {i} step {t}");
                assert_eq!(b.term[i], r.terminated);
                assert_eq!(b.outcome[i], outcome_code(r.outcome));
                pending_reset[i] = r.terminated;
                ends += usize::from(r.terminated);
            }
            lone[i].observe(&mut expect);
            assert_eq!(
                &b.obs[i * size..(i + 1) * size],
                &expect[..],
                "env {i} step {t}"
            );
            assert!(!b.trunc[i]);
        }
    }
    assert!(
        ends >= 2 * n,
        "several autoresets were exercised, got {ends}"
    );
}

/// Point-mass scenarios covering every branch of the lane step: both regimes and layouts,
/// each strategy, one, three and eight pursuers, both shapings, the time and start-margin
/// observations, body-frame drives and the bias an escape keeps.
fn variants() -> Vec<(String, Scenario)> {
    let swap = |text: &str, from: &str, to: &str| {
        assert!(text.contains(from), "{from} is in the scenario");
        text.replace(from, to)
    };
    let mut out = Vec::new();
    for name in [
        "paper-slow",
        "paper-fast",
        "slow-3",
        "slow-4",
        "fast-3",
        "fast-4",
    ] {
        let (_, text) = crate::scenario::BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap();
        for strategy in ["pure", "intercept", "encircle", "voronoi"] {
            let text = swap(
                text,
                "strategy = \"voronoi\"",
                &format!("strategy = \"{strategy}\""),
            );
            for n in [1, 3, 8] {
                let s = Scenario::from_toml(&text, name).unwrap();
                out.push((
                    format!("{name} {strategy} n={n}"),
                    s.with_pursuers(n).unwrap(),
                ));
            }
        }
        let changes = [
            ("shaping = \"difference\"", "shaping = \"potential-based\""),
            (
                "time_aware = false",
                "time_aware = true\nstart_margin = true",
            ),
            ("action_frame = \"world\"", "action_frame = \"body\""),
            (
                "shaping = \"difference\"",
                "shaping = \"difference\"\nescape_keeps_bias = true",
            ),
        ];
        for (from, to) in changes {
            let s = Scenario::from_toml(&swap(text, from, to), name).unwrap();
            out.push((format!("{name} {to}"), s));
        }
    }
    out
}

/// Every env of a batch, stepped with every vector extension this CPU has, equals a lone Env on its seed stream bit for bit: observations, rewards, outcomes.
#[test]
fn lanes_are_lone_envs_bit_for_bit_in_every_variant() {
    let n = WIDTH + 3; // a padded last lane group
    let extensions: Vec<VectorExtension> = [
        VectorExtension::Avx512,
        VectorExtension::Avx2,
        VectorExtension::Portable,
    ]
    .into_iter()
    .filter(|e| e.is_available())
    .collect();
    let mut episodes_ended = 0;
    for (label, s) in variants() {
        let size = Env::new(&s).observation_size();
        let seeds: Vec<u64> = (0..n as u64).map(|i| 1000 + 17 * i).collect();
        // The lone envs' trace.
        let mut lone: Vec<Env> = seeds
            .iter()
            .map(|&seed| {
                let mut e = Env::new(&s);
                e.reset(seed);
                e
            })
            .collect();
        let mut streams: Vec<(u64, bool)> = vec![(0, false); n];
        let mut expect = Vec::new();
        let mut row = vec![0.0f32; size];
        for t in 0..450 {
            for i in 0..n {
                let (episode, pending) = &mut streams[i];
                if *pending {
                    *episode += 1;
                    lone[i].reset(stream_episode_seed(seeds[i], *episode));
                    *pending = false;
                    expect.push((0.0f64.to_bits(), 0u8));
                } else {
                    let r = lone[i].step(action(t, i));
                    *pending = r.terminated;
                    episodes_ended += usize::from(r.terminated);
                    expect.push((r.reward.total.to_bits(), outcome_code(r.outcome)));
                }
                lone[i].observe(&mut row);
                expect.extend(row.iter().map(|v| (v.to_bits() as u64, 9)));
            }
        }
        for &extension in &extensions {
            let mut batch = BatchEnv::new(&s, n, 1);
            batch.set_vector_extension(extension).unwrap();
            let mut b = Buffers::new(n, size);
            batch.reset(&seeds, &mut b.obs);
            let mut got = Vec::with_capacity(expect.len());
            for t in 0..450 {
                let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
                batch.step(&actions, b.out());
                for i in 0..n {
                    got.push((b.rew[i].to_bits(), b.outcome[i]));
                    let obs = &b.obs[i * size..(i + 1) * size];
                    got.extend(obs.iter().map(|v| (v.to_bits() as u64, 9)));
                }
            }
            if let Some(k) = (0..expect.len()).find(|&k| got[k] != expect[k]) {
                panic!("{label}, {extension:?}: entry {k} differs");
            }
        }
    }
    assert!(
        episodes_ended > 1000,
        "autoresets exercised: {episodes_ended}"
    );
}

#[test]
fn only_an_available_extension_is_taken() {
    let s = Scenario::load("slow-3").unwrap();
    let mut batch = BatchEnv::new(&s, 3, 1);
    assert_eq!(batch.vector_extension(), VectorExtension::best());
    assert!(VectorExtension::best().is_available());
    for e in [
        VectorExtension::Portable,
        VectorExtension::Avx2,
        VectorExtension::Avx512,
    ] {
        match batch.set_vector_extension(e) {
            Ok(()) => assert!(e.is_available() && batch.vector_extension() == e),
            Err(err) => {
                assert!(!e.is_available());
                assert_eq!(err.to_string(), format!("this CPU has no {}", e.name()));
            }
        }
    }
    assert_eq!(
        UnavailableExtension(VectorExtension::Avx2).to_string(),
        "this CPU has no avx2"
    );
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let s = Scenario::load("fast-4").unwrap();
    let one = threaded_trace(&s, 37, 1, 600);
    assert_eq!(one, threaded_trace(&s, 37, 2, 600));
    assert_eq!(one, threaded_trace(&s, 37, 3, 600));
}

/// Robot games are shared out one by one: every requested thread up to one per game.
#[test]
fn robot_batches_use_a_thread_per_game_and_do_not_depend_on_it() {
    let s = Scenario::load("robot-fast-3").unwrap();
    let one = threaded_trace(&s, 5, 1, 150);
    assert_eq!(one, threaded_trace(&s, 5, 2, 150));
    assert_eq!(one, threaded_trace(&s, 5, 5, 150));
    assert_eq!(
        BatchEnv::new(&Scenario::load("slow-3").unwrap(), 9, 4).threads(),
        2
    );
}

/// Observations, rewards and outcomes of `n` envs of `s` on `threads` threads over `steps`
/// steps, as bits; checks the batch took every thread it could (one per unit of work).
fn threaded_trace(s: &Scenario, n: usize, threads: usize, steps: usize) -> Vec<u64> {
    let mut batch = BatchEnv::new(s, n, threads);
    let unit = batch.games.unit();
    assert_eq!(batch.threads(), threads.min(n.div_ceil(unit)));
    let mut b = Buffers::new(n, batch.observation_size());
    let seeds: Vec<u64> = (0..n as u64).collect();
    batch.reset(&seeds, &mut b.obs);
    let mut trace = Vec::new();
    for t in 0..steps {
        let actions: Vec<Action> = (0..n).map(|i| action(t, i)).collect();
        batch.step(&actions, b.out());
        trace.extend(b.obs.iter().map(|v| v.to_bits() as u64));
        trace.extend(b.rew.iter().map(|v| v.to_bits()));
        trace.extend(b.outcome.iter().map(|&v| v as u64));
    }
    trace
}

#[test]
fn the_step_after_an_end_resets_and_ignores_the_action() {
    let s = Scenario::load("slow-3").unwrap();
    let mut batch = BatchEnv::new(&s, 1, 1);
    let size = batch.observation_size();
    let mut b = Buffers::new(1, size);
    batch.reset(&[3], &mut b.obs);
    let mut t = 0;
    while !b.term[0] {
        batch.step(&[Action::Idle], b.out());
        t += 1;
        assert!(t <= 400, "an episode ends by the horizon");
    }
    assert_ne!(b.outcome[0], 0);
    batch.step(&[Action::Right], b.out());
    let mut fresh = Env::new(&s);
    fresh.reset(stream_episode_seed(3, 1));
    let mut expect = vec![0.0f32; size];
    fresh.observe(&mut expect);
    assert_eq!(
        b.obs, expect,
        "the first observation of episode 1, the action ignored"
    );
    assert_eq!((b.rew[0], b.term[0], b.outcome[0]), (0.0, false, 0));
    assert_eq!(batch.world(0).step, 0);
}
