use super::*;

/// An expert of a hundredth of the default budget: these tests check the distillation, not
/// the planner, whose default search costs seconds per episode.
fn light_expert() -> PlannerConfig {
    PlannerConfig {
        budget: 200,
        heavy_budget: 200,
        ..PlannerConfig::default()
    }
}

fn short(expert: Expert) -> DistillConfig {
    DistillConfig {
        iterations: 2,
        episodes: 2,
        epochs: 4,
        expert,
        planner: light_expert(),
        ..DistillConfig::default()
    }
}

#[test]
fn a_short_distillation_learns_to_agree_with_the_planner_whatever_the_thread_count() {
    let s = Scenario::load("slow-3").unwrap();
    let config = short(Expert::Stateful);
    let mut reports = Vec::new();
    let a = distill(&s, &config, 3, "test", None, |r| reports.push(*r)).unwrap();
    assert_eq!(reports.len(), 2);
    assert!(reports[1].samples > reports[0].samples);
    assert_eq!(a.samples, reports[1].samples);
    assert!(reports.iter().all(|r| r.labelled_now));
    // Five actions: chance agreement is about 0.2.
    assert!(reports[1].agreement.argmax > 0.4, "{reports:?}");
    // Replayed on two threads: the same labels in the same order, so the same bytes.
    let two = DistillConfig {
        threads: 2,
        ..config.clone()
    };
    let b = distill(&s, &two, 3, "test", None, |_| {}).unwrap();
    assert_eq!(a.policy.to_bytes(), b.policy.to_bytes());
    assert!(DistillConfig {
        threads: 0,
        ..DistillConfig::default()
    }
    .check()
    .unwrap_err()
    .to_string()
    .contains("distill.threads"));
    assert!(DistillConfig {
        episodes: 0,
        ..DistillConfig::default()
    }
    .check()
    .unwrap_err()
    .to_string()
    .contains("distill.episodes"));
}

/// The stateless expert with soft targets: a short run agrees with its labels better than
/// chance, replays bit for bit, and soft targets without it are refused.
/// A two-iteration run of `config`: its second iteration adds labels, agrees with them better
/// than chance, and a second run gives the same policy bytes.
fn learns_and_replays(s: &Scenario, config: &DistillConfig) {
    let mut reports = Vec::new();
    let a = distill(s, config, 3, "test", None, |r| reports.push(*r)).unwrap();
    assert!(reports[1].samples > reports[0].samples);
    assert!(reports[1].agreement.argmax > 0.3, "{reports:?}");
    let b = distill(s, config, 3, "test", None, |_| {}).unwrap();
    assert_eq!(a.policy.to_bytes(), b.policy.to_bytes());
}

#[test]
fn a_stateless_soft_distillation_learns_and_is_deterministic() {
    let s = Scenario::load("slow-3").unwrap();
    let config = DistillConfig {
        episodes: 1,
        soft_temperature: 20.0,
        ..short(Expert::Stateless)
    };
    learns_and_replays(&s, &config);
    let err = DistillConfig {
        soft_temperature: 5.0,
        ..DistillConfig::default()
    }
    .check()
    .unwrap_err()
    .to_string();
    assert!(err.contains("distill.soft_temperature"), "{err}");
}

/// A run stopped after its first iteration and started again with the same labels file ends
/// in the bytes of an unbroken run, labelling only the second iteration; a wider network
/// starts from the recorded iteration 0 and labels its own rounds; a file labelled otherwise,
/// or damaged, is refused by name.
#[test]
fn a_labels_file_continues_a_run_and_teaches_another_width() {
    let s = Scenario::load("fast-3").unwrap();
    let config = DistillConfig {
        episodes: 1,
        ..short(Expert::Stateless)
    };
    let unbroken = distill(&s, &config, 5, "test", None, |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("labels.bin");
    let first = DistillConfig {
        iterations: 1,
        ..config.clone()
    };
    distill(&s, &first, 5, "test", Some(&path), |_| {}).unwrap();
    let one_iteration = std::fs::read(&path).unwrap();
    let mut reports = Vec::new();
    let continued = distill(&s, &config, 5, "test", Some(&path), |r| reports.push(*r)).unwrap();
    assert_eq!(
        reports.iter().map(|r| r.labelled_now).collect::<Vec<_>>(),
        [false, true]
    );
    assert_eq!(continued.policy.to_bytes(), unbroken.policy.to_bytes());
    assert!(std::fs::read(&path).unwrap().len() > one_iteration.len());

    // Another width shares iteration 0, the expert's own episodes, and labels its own round
    // (DAgger on its own visits); the first student's run is kept beside it.
    let wide = DistillConfig {
        hidden: vec![16, 16],
        ..config.clone()
    };
    let alone = distill(&s, &wide, 5, "test", None, |_| {}).unwrap();
    let mut reports = Vec::new();
    let w = distill(&s, &wide, 5, "test", Some(&path), |r| reports.push(*r)).unwrap();
    assert_eq!(
        reports.iter().map(|r| r.labelled_now).collect::<Vec<_>>(),
        [false, true]
    );
    assert_eq!(w.policy.to_bytes(), alone.policy.to_bytes());
    let file = LabelsFile::from_bytes(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(file.runs.len(), 2);
    let (narrow_run, wide_run) = (&file.runs[0], &file.runs[1]);
    assert_eq!(narrow_run.iterations[0], wide_run.iterations[0]);
    let first = narrow_run.iterations[0].states as usize;
    assert_eq!(
        narrow_run.data.prefix(first),
        wide_run.data.prefix(first),
        "iteration 0 shared"
    );
    assert_ne!(narrow_run.data, wide_run.data, "each student's own round");
    let mut reports = Vec::new();
    let again = distill(&s, &config, 5, "test", Some(&path), |r| reports.push(*r)).unwrap();
    assert!(reports.iter().all(|r| !r.labelled_now));
    assert_eq!(again.policy.to_bytes(), unbroken.policy.to_bytes());

    let err = distill(&s, &config, 6, "test", Some(&path), |_| {}).unwrap_err();
    assert!(err.contains("recorded with another seed"), "{err}");
    let slow = Scenario::load("slow-3").unwrap();
    let err = distill(&slow, &config, 5, "test", Some(&path), |_| {}).unwrap_err();
    assert!(err.contains("recorded with another scenario"), "{err}");

    let bytes = std::fs::read(&path).unwrap();
    let damaged = dir.path().join("damaged.bin");
    for (what, b, expected) in [
        ("cut", bytes[..bytes.len() - 7].to_vec(), "truncated"),
        (
            "flipped",
            {
                let mut b = bytes.clone();
                let last = b.len() - 1;
                b[last] ^= 1;
                b
            },
            "corrupted",
        ),
        (
            "policy",
            unbroken.policy.to_bytes(),
            "not an evasion labels file",
        ),
    ] {
        std::fs::write(&damaged, &b).unwrap();
        let err = distill(&s, &config, 5, "test", Some(&damaged), |_| {}).unwrap_err();
        assert!(
            err.contains(expected) && err.contains("damaged.bin"),
            "{what}: {err}"
        );
    }

    // Well-formed files (re-framed after the edit) holding a value no labelling writes.
    let recorded = LabelsFile::from_bytes(&bytes).unwrap();
    let data = &recorded.runs[0].data;
    let n = data.len();
    let mut nan = recorded.clone();
    nan.runs[0].data.obs[data.dim + 3] = f32::NAN;
    let mut soft = recorded.clone();
    soft.runs[0].data.targets = vec![0.2; 5 * n];
    soft.runs[0].data.targets[5 * (n - 1)..].copy_from_slice(&[0.5, 0.5, 0.5, 0.0, 0.0]);
    for (file, expected) in [
        (
            nan,
            "record 1: observation value 3 is NaN, observations must be finite".to_string(),
        ),
        (
            soft,
            format!(
                "record {}: soft targets sum to 1.5, a distribution sums to 1",
                n - 1
            ),
        ),
    ] {
        std::fs::write(&damaged, file.to_bytes()).unwrap();
        let err = distill(&s, &config, 5, "test", Some(&damaged), |_| {}).unwrap_err();
        assert_eq!(err, format!("labels {}: {expected}", damaged.display()));
    }
}

/// The test episodes: the expert's own held-out states, each labelled, and the network's
/// agreement on them.
/// The labels file reads back what it wrote for every expert and teacher setting: bincode has no
/// field names, so a field left out of the bytes would shift every one after it.
#[test]
fn a_labels_file_reads_back_every_expert_it_records() {
    use super::store::{LabelSource, LabelsFile};
    use crate::agents::planner::TeacherConfig;
    let s = Scenario::load("fast-3").unwrap();
    let teacher = TeacherConfig::default();
    for expert in [
        Expert::Stateful,
        Expert::Stateless,
        Expert::Teacher(teacher),
        Expert::Teacher(TeacherConfig { hold: 8, ..teacher }),
        Expert::Teacher(TeacherConfig {
            heavy_budget: 40_000,
            heavy_until: 40,
            ..teacher
        }),
    ] {
        let config = DistillConfig {
            expert,
            ..DistillConfig::default()
        };
        let file = LabelsFile {
            source: LabelSource::of(&s, &config, 3),
            runs: Vec::new(),
        };
        let back = LabelsFile::from_bytes(&file.to_bytes());
        assert_eq!(back.as_ref(), Ok(&file), "{expert:?}");
    }
}

#[test]
fn test_episodes_measure_agreement_off_the_training_data() {
    let s = Scenario::load("slow-3").unwrap();
    let config = DistillConfig {
        iterations: 1,
        episodes: 2,
        test_episodes: 2,
        test_seed_base: Some(2_000_000),
        validation_episodes: 4,
        ..short(Expert::Stateless)
    };
    let d = distill(&s, &config, 3, "test", None, |_| {}).unwrap();
    let t = d.test.expect("asked for test episodes");
    assert_eq!((t.episodes, t.seed_base), (2, Some(2_000_000)));
    assert!(t.states > 2);
    assert!(
        (0.0..=1.0).contains(&t.agreement.argmax) && t.agreement.argmax > 0.2,
        "{t:?}"
    );
    assert!([0.0, 0.5, 1.0].contains(&t.expert_success), "{t:?}");
    let v = d.validation_success.expect("asked for validation episodes");
    assert!([0.0, 0.25, 0.5, 0.75, 1.0].contains(&v), "{v}");
    let none = distill(
        &s,
        &DistillConfig {
            test_episodes: 0,
            ..config
        },
        3,
        "test",
        None,
        |_| {},
    );
    assert_eq!(none.unwrap().test, None);
}

/// The teacher as the expert: a short soft run learns its labels better than chance and replays
/// bit for bit; a teacher of budget 0 is refused by name.
#[test]
fn a_teacher_distillation_learns_and_is_deterministic() {
    let s = Scenario::load("fast-3").unwrap();
    let teacher = crate::agents::planner::TeacherConfig {
        budget: 300,
        aligned: true,
        hold: 1,
        ..Default::default()
    };
    let config = DistillConfig {
        episodes: 1,
        soft_temperature: 0.05,
        ..short(Expert::Teacher(teacher))
    };
    learns_and_replays(&s, &config);
    let err = DistillConfig {
        expert: Expert::Teacher(crate::agents::planner::TeacherConfig {
            budget: 0,
            aligned: true,
            hold: 1,
            ..Default::default()
        }),
        ..DistillConfig::default()
    }
    .check()
    .unwrap_err()
    .to_string();
    assert!(err.contains("distill.expert.teacher.budget"), "{err}");
}

/// Regressing the teacher's values with DAgger's mixture: a short run gives the same bytes on
/// a rerun and on two threads (the teacher's labels are spread over games, each a function of
/// its seed), agrees within epsilon at least as often as by argmax, counts what its labels cost,
/// and writes a policy the DQN's player reads whose settings are the distillation's.
#[test]
fn a_value_regression_distillation_replays_on_any_thread_count_and_records_its_settings() {
    let s = Scenario::load("slow-3").unwrap();
    let teacher = crate::agents::planner::TeacherConfig {
        budget: 300,
        aligned: true,
        hold: 1,
        ..Default::default()
    };
    let config = DistillConfig {
        episodes: 2,
        loss: Loss::ValueRegression,
        beta_decay: 0.5,
        test_episodes: 1,
        ..short(Expert::Teacher(teacher))
    };
    let mut reports = Vec::new();
    let a = distill(&s, &config, 3, "test", None, |r| reports.push(*r)).unwrap();
    for r in &reports {
        let within = r.agreement.within_epsilon.expect("the teacher's values");
        assert!(within >= r.agreement.argmax, "{r:?}");
    }
    let t = a.test.expect("asked for a test episode");
    assert_eq!(t.seed_base, None);
    assert!(t.agreement.within_epsilon.is_some());
    let c = a.labelling;
    assert_eq!(c.labels as usize, a.samples + t.states);
    assert!(c.sim_steps >= c.labels * 5 * 300, "{c:?}");
    let two = DistillConfig {
        threads: 2,
        ..config.clone()
    };
    let b = distill(&s, &two, 3, "test", None, |_| {}).unwrap();
    assert!(a.policy.to_bytes() == b.policy.to_bytes(), "two threads");
    let again = distill(&s, &config, 3, "test", None, |_| {}).unwrap();
    assert!(a.policy.to_bytes() == again.policy.to_bytes(), "a rerun");
    // The mixture is part of the play: without it the second round's states differ.
    let own = DistillConfig {
        beta_decay: 0.0,
        ..config.clone()
    };
    let o = distill(&s, &own, 3, "test", None, |_| {}).unwrap();
    assert!(o.policy.to_bytes() != a.policy.to_bytes());

    let settings = &a.policy.settings;
    for line in [
        "hidden = [64, 64]",
        "[distill]",
        "loss = \"value-regression\"",
        "beta_decay = 0.5",
        "[distill.expert.teacher]",
        "budget = 300",
    ] {
        assert!(settings.contains(line), "{line} in {settings}");
    }
    assert!(!settings.contains("threads"), "{settings}");
    assert!(
        !settings.contains("epsilon_start"),
        "no DQN training keys: {settings}"
    );
    crate::learn::dqn::agent::GreedyDqn::from_policy(&a.policy, &s, "test").unwrap();
}

/// Each rule of the new settings is refused by key.
#[test]
fn value_regression_and_mixing_settings_are_checked() {
    let teacher = Expert::Teacher(crate::agents::planner::TeacherConfig::default());
    for (config, key) in [
        (
            DistillConfig {
                loss: Loss::ValueRegression,
                expert: Expert::Stateless,
                ..DistillConfig::default()
            },
            "distill.loss value-regression needs the teacher's values",
        ),
        (
            DistillConfig {
                loss: Loss::ValueRegression,
                expert: teacher,
                soft_temperature: 0.05,
                ..DistillConfig::default()
            },
            "distill.soft_temperature is for the cross-entropy",
        ),
        (
            DistillConfig {
                beta_decay: 1.0,
                ..DistillConfig::default()
            },
            "distill.beta_decay must be in [0, 1), got 1",
        ),
        (
            DistillConfig {
                agreement_epsilon: -0.1,
                ..DistillConfig::default()
            },
            "distill.agreement_epsilon must be finite and >= 0",
        ),
    ] {
        let err = config.check().unwrap_err().to_string();
        assert!(err.starts_with(key), "{err}");
    }
}

/// A student of tracked headings: the teacher labels each of its choices, a rerun and two
/// threads give the same bytes, and the policy file plays through the registry as the
/// distillation's own validation played it (the same successes on the same episodes); an
/// observation alone cannot play it, and the set is refused where it cannot work.
#[test]
fn a_student_of_tracked_headings_plays_as_its_distillation_measured_it() {
    use crate::agents::planner::{ActionSet, TeacherConfig};
    let s = Scenario::load("slow-3").unwrap();
    let teacher = TeacherConfig {
        budget: 300,
        aligned: true,
        hold: 1,
        ..Default::default()
    };
    let config = DistillConfig {
        episodes: 1,
        actions: ActionSet::Headings(4),
        loss: Loss::ValueRegression,
        validation_episodes: 3,
        ..short(Expert::Teacher(teacher))
    };
    let a = distill(&s, &config, 5, "test", None, |_| {}).unwrap();
    // Five choices (flee and four headings), each searched at the budget or more but flee's.
    assert!(a.labelling.sim_steps >= a.labelling.labels * 4 * 300);
    assert!(
        a.policy
            .settings
            .contains("[distill.actions]\nheadings = 4"),
        "{}",
        a.policy.settings
    );
    let two = DistillConfig {
        threads: 2,
        ..config.clone()
    };
    let b = distill(&s, &two, 5, "test", None, |_| {}).unwrap();
    assert!(a.policy.to_bytes() == b.policy.to_bytes(), "two threads");

    assert_eq!(
        recorded_action_set(&a.policy, "test").unwrap(),
        ActionSet::Headings(4)
    );
    let player = crate::learn::registry::agent_from_policy(&a.policy, &s, "test").unwrap();
    assert_eq!(player.name(), "distilled");
    assert_eq!(
        Some(registry_success(&a.policy, &s, 5, 3)),
        a.validation_success
    );
    let err = crate::learn::registry::ObservationPolicy::new(&a.policy, &s, "p.bin")
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("steers from the evader's state"), "{err}");

    for (bad, key) in [
        (
            DistillConfig {
                actions: ActionSet::Headings(4),
                expert: Expert::Stateless,
                ..DistillConfig::default()
            },
            "distill.actions flee and 4 tracked headings need the teacher's values",
        ),
        (
            DistillConfig {
                actions: ActionSet::Headings(5),
                ..config.clone()
            },
            "distill.actions flee and 5 tracked headings: planner.candidates.headings is 32",
        ),
    ] {
        let err = bad.check().unwrap_err().to_string();
        assert!(err.starts_with(key), "{err}");
    }
}

/// A student whose decisions hold 4 steps: only the decision steps are labelled (a surviving
/// slow-3 teacher episode of 400 steps gives 100 states), the policy file records the interval
/// and plays through the registry as the distillation's own validation played it, and a hold the
/// student cannot play is refused by key.
#[test]
fn a_student_of_held_decisions_is_labelled_and_plays_on_its_decision_steps() {
    use crate::agents::planner::{ActionSet, TeacherConfig};
    let s = Scenario::load("slow-3").unwrap();
    let teacher = TeacherConfig {
        budget: 300,
        aligned: true,
        hold: 4,
        ..Default::default()
    };
    let config = DistillConfig {
        episodes: 1,
        soft_temperature: 0.05,
        validation_episodes: 3,
        ..short(Expert::Teacher(teacher))
    };
    assert_eq!(config.decision_interval(), 4);
    let mut reports = Vec::new();
    let a = distill(&s, &config, 5, "test", None, |r| reports.push(*r)).unwrap();
    assert_eq!(
        reports[0].play_success, 1.0,
        "the teacher survives its episode"
    );
    assert_eq!(reports[0].samples, 400 / 4);
    assert!(a.policy.settings.contains("decision_interval = 4"));
    let two = DistillConfig {
        threads: 2,
        ..config.clone()
    };
    let b = distill(&s, &two, 5, "test", None, |_| {}).unwrap();
    assert!(a.policy.to_bytes() == b.policy.to_bytes(), "two threads");

    let player = crate::learn::registry::agent_from_policy(&a.policy, &s, "test").unwrap();
    assert_eq!(player.decision_interval(), 4);
    assert_eq!(
        Some(registry_success(&a.policy, &s, 5, 3)),
        a.validation_success
    );

    for (hold, actions, message) in [
        (
            4,
            ActionSet::Headings(4),
            "distill.expert.teacher.hold held decisions are for a student of the drives",
        ),
        (
            1001,
            ActionSet::Drives,
            "distill.expert.teacher.hold must be <= 1000, got 1001",
        ),
        (
            0,
            ActionSet::Drives,
            "distill.expert.teacher.hold must be >= 1, got 0",
        ),
    ] {
        let bad = DistillConfig {
            expert: Expert::Teacher(TeacherConfig { hold, ..teacher }),
            actions,
            ..config.clone()
        };
        let err = bad.check().unwrap_err().to_string();
        assert!(err.starts_with(message), "{err}");
    }
}

/// The success of `policy`, played through the registry's player (as `evasion eval` plays it),
/// on the first `episodes` validation episodes of `seed`: what a distillation's own validation
/// reports for the same episodes.
fn registry_success(policy: &PolicyFile, s: &Scenario, seed: u64, episodes: u64) -> f64 {
    let mut escaped = 0;
    for i in 0..episodes {
        let mut player = crate::learn::registry::agent_from_policy(policy, s, "test").unwrap();
        let mut env = crate::sim::Env::new(s);
        env.reset(seeds::validation_episode_seed(seed, i));
        let mut obs = vec![0.0f32; s.observation_size()];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let outcome = loop {
            env.observe(&mut obs);
            let percept = crate::agents::Percept {
                observation: &obs,
                world: env.world(),
            };
            let action = player.act(&percept, crate::agents::ActMode::Greedy, &mut rng);
            if let Some(o) = env.step(action).outcome {
                break o;
            }
        };
        escaped += usize::from(outcome.is_success());
    }
    escaped as f64 / episodes as f64
}

/// The final fit runs after the last iteration and labels nothing: a run with it reads every
/// state from the labels file of a run without it, its network differs, its settings record the
/// passes (and a run without them records no such key), and it reports the fit it made.
#[test]
fn a_final_fit_trains_on_the_recorded_states_alone() {
    let s = Scenario::load("fast-3").unwrap();
    let config = DistillConfig {
        episodes: 1,
        ..short(Expert::Stateless)
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("labels.bin");
    let plain = distill(&s, &config, 5, "test", Some(&path), |_| {}).unwrap();
    assert!(plain.final_fit.is_none());
    assert!(!plain.policy.settings.contains("final_epochs"));
    let written = std::fs::read(&path).unwrap();
    let fitted_config = DistillConfig {
        final_epochs: 3,
        ..config.clone()
    };
    let mut reports = Vec::new();
    let fitted = distill(&s, &fitted_config, 5, "test", Some(&path), |r| {
        reports.push(*r)
    })
    .unwrap();
    assert!(reports.iter().all(|r| !r.labelled_now), "{reports:?}");
    assert_eq!(fitted.labelling.labels, 0);
    assert_eq!(std::fs::read(&path).unwrap(), written);
    assert_eq!(fitted.samples, plain.samples);
    assert_ne!(fitted.policy.payload, plain.policy.payload);
    assert!(fitted.policy.settings.contains("final_epochs = 3"));
    let fit = fitted.final_fit.unwrap();
    assert_eq!(fit.epochs, 3);
    assert!(fit.loss.is_finite() && fit.loss > 0.0, "{fit:?}");
    assert!((0.0..=1.0).contains(&fit.agreement.argmax), "{fit:?}");
    // The same bytes again: the step sizes are a function of the epoch alone.
    let again = distill(&s, &fitted_config, 5, "test", Some(&path), |_| {}).unwrap();
    assert_eq!(again.policy.to_bytes(), fitted.policy.to_bytes());
}
