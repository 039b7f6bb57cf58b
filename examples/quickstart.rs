//! The library in a few lines: a scenario, the game stepped by hand, a learner trained, its
//! policy evaluated on held-out episodes. `cargo run --release --example quickstart`.

use evasion::{
    build_learner, evaluate_policy, Action, Env, EvalSettings, LearnerConfig, LearnerKind, Preset,
    Provenance, Scenario, ScenarioFacts, Trainer,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A built-in scenario (or a path to a TOML file), checked once.
    let scenario = Scenario::load("slow-3")?;

    // The game: reset from a seed, step with one of the five drives (eq. 20).
    let mut env = Env::new(&scenario);
    env.reset(7);
    let mut steps = 0;
    while !env.is_done() {
        env.step(Action::from_index(steps % Action::COUNT));
        steps += 1;
    }
    println!(
        "a scripted evader lasted {steps} steps: {:?}",
        env.outcome()
    );

    // A learner with the tuned settings, trained step by step.
    let steps = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(50_000u64);
    let config = LearnerConfig::preset(Preset::Tuned, scenario.regime);
    let learner = build_learner(LearnerKind::Qtable, &config, &scenario, 1)?;
    let mut trainer = Trainer::new(&scenario, learner, 1);
    for _ in 0..steps {
        trainer.step();
    }
    println!(
        "trained {} env steps over {} episodes",
        trainer.state.env_steps, trainer.state.episodes
    );

    // Its greedy policy, as a policy file would hold it, on 100 held-out episodes.
    let policy = trainer.learner.policy(
        ScenarioFacts::of(&scenario),
        Provenance::new("examples/quickstart", 1, steps),
    );
    let settings = EvalSettings::new(100, 1_000_000);
    let summary = evaluate_policy(&policy, "quickstart", &scenario, &settings)?;
    println!(
        "held-out success {:.2} [{:.2}, {:.2}]",
        summary.success_rate, summary.wilson_low, summary.wilson_high
    );
    Ok(())
}
