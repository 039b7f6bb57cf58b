//! Runs many env steps of one scenario and strategy: a fixed workload for profilers
//! (`valgrind --tool=callgrind target/release/examples/step_loop voronoi 3 200000`).

use evasion::scenario::{Scenario, StrategyKind};
use evasion::sim::{Action, Env};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let strategy = match args.get(1).map(String::as_str).unwrap_or("voronoi") {
        "pure" => StrategyKind::Pure,
        "intercept" => StrategyKind::Intercept,
        "encircle" => StrategyKind::Encircle,
        _ => StrategyKind::Voronoi,
    };
    let n: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(3);
    let steps: u64 = args
        .get(3)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let mut s = Scenario::load("slow-3")
        .unwrap()
        .with_pursuers(n)
        .unwrap()
        .to_spec();
    s.strategy = strategy;
    let s = s.check("step_loop").unwrap();
    let mut env = Env::new(&s);
    let mut obs = vec![0.0f32; env.observation_size()];
    let (mut seed, mut total) = (0, 0.0);
    let start = std::time::Instant::now();
    for i in 0..steps {
        if env.is_done() {
            seed += 1;
            env.reset(seed);
        }
        total += env.step(Action::from_index((i % 5) as usize)).reward.total;
        env.observe(&mut obs);
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{steps} steps in {secs:.3} s: {:.2} M steps/s (checksum {total:.3})",
        steps as f64 / secs / 1e6
    );
}
