//! Every framed file format and its versions, named in one place (`docs/formats.md` describes
//! each body). A build writes the newest version that can hold what it writes and reads every
//! version of the range.

/// One version of a framed file format ([`crate::persist::codec`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FormatVersion {
    /// The file kind's 8-byte magic.
    pub magic: &'static [u8; 8],
    pub version: u32,
}

/// A policy file (`*.bin` under `policies/`, a run's `policy.bin`), version 1: the learner's
/// kind, its settings as TOML, the scenario facts it was trained for, its provenance and its
/// parameters.
pub const POLICY_V1: FormatVersion = FormatVersion {
    magic: b"EVASIONP",
    version: 1,
};

/// A run's `checkpoint.bin`, version 1: the trainer's counters, schedule and RNG with the
/// episode in progress of one environment, the learner's checkpoint bytes, and how much of
/// `metrics.csv` and `log.txt` belongs to it.
pub const CHECKPOINT_V1: FormatVersion = FormatVersion {
    magic: b"EVASIONK",
    version: 1,
};

/// A run's `checkpoint.bin` on several environments, version 2: version 1's body, then the other
/// environments' episodes in progress and their round. A run on one environment writes version 1.
pub const CHECKPOINT_V2_ENVS: FormatVersion = FormatVersion {
    magic: b"EVASIONK",
    version: 2,
};

/// A run's `checkpoint.bin` taken mid-round on a batched simulator, version 3: version 2's body,
/// then what the round's batched step played ahead of the trainer
/// ([`crate::learn::train::RoundAhead`]). Between rounds a run writes version 2 (or 1).
pub const CHECKPOINT_V3_ROUND: FormatVersion = FormatVersion {
    magic: b"EVASIONK",
    version: 3,
};

/// A distillation's labels file (`evasion distill --labels`), version 4: what the labels depend
/// on (the scenario's TOML, seed, expert, the student's action set and the planner settings,
/// episodes per iteration), then one run per student, each with the student whose play its
/// DAgger rounds followed, each finished iteration's end and escapes, and every labelled state
/// (observation, choice, and per choice the soft target and the teacher's value). The teacher's
/// settings hold every field (its opening budget too). Versions 1 (one student's iterations), 2
/// (the five drives only) and 3 (the teacher without an opening, and at one step unreadable) are
/// no longer read.
pub const LABELS_V4: FormatVersion = FormatVersion {
    magic: b"EVASIONL",
    version: 4,
};

/// The learner section of a PQN run's checkpoint (inside `CHECKPOINT_V2_ENVS`, or version 1 for
/// one game), version 1: the network with its normalisation, both optimiser states, the rollout
/// in progress (each decision with a terminal flag), every game's held decision and the
/// counters. The section starts with its version number, so another layout is refused by number
/// rather than misread. Still read.
pub const PQN_CHECKPOINT_SECTION_V1: u32 = 1;

/// Version 2 of PQN's learner section, the one written: version 1's layout with each decision's
/// end told as continues / truncated / terminal, so that a decision that ends a cut-short
/// episode takes no lambda-return of the next episode's (`learn::pqn::returns`).
pub const PQN_CHECKPOINT_SECTION_V2: u32 = 2;
