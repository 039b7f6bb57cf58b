//! `checkpoint.bin`: everything the rest of a run depends on, in a framed file (formats
//! `CHECKPOINT_V1` / `CHECKPOINT_V2_ENVS`, `docs/formats.md`), replaced atomically.

use super::*;
use crate::learn::train::RoundAhead;
use crate::persist::codec::{self, FrameError};
use crate::persist::formats::{CHECKPOINT_V1, CHECKPOINT_V2_ENVS, CHECKPOINT_V3_ROUND};

const CHECKPOINT_MAGIC: &[u8; 8] = CHECKPOINT_V1.magic;
const CHECKPOINT_VERSION: u32 = CHECKPOINT_V1.version;
/// The other environments' episodes and round follow version 1's body
/// ([`crate::learn::train::OtherEnvs`]).
const CHECKPOINT_VERSION_ENVS: u32 = CHECKPOINT_V2_ENVS.version;
/// The round played ahead follows version 2's body ([`RoundAhead`]).
const CHECKPOINT_VERSION_ROUND: u32 = CHECKPOINT_V3_ROUND.version;

/// `checkpoint.bin`: everything the rest of the run depends on.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub(super) trainer: TrainerState,
    /// [`crate::agents::Learner::checkpoint`] bytes.
    pub(super) learner: Vec<u8>,
    /// Rows of `metrics.csv` (after the header) that belong to this state.
    pub(super) metrics_rows: u64,
    /// Lines of `log.txt` that belong to this state.
    pub(super) log_lines: u64,
    /// Training wall time up to this checkpoint.
    pub(super) wall_s: f64,
    /// The budget was reached and the last episode closed; only the policy may be missing.
    pub(super) complete: bool,
    /// Taken mid-round on a batched simulator: what its step played ahead (format 3 only).
    #[serde(skip)]
    pub(super) round: Option<RoundAhead>,
}

impl Checkpoint {
    /// A framed file ([`crate::persist::codec`]) around the bincode body: a file copied or truncated by hand
    /// is refused instead of resuming from garbage.
    pub(super) fn to_bytes(&self) -> Vec<u8> {
        let mut body = bincode::serialize(self).expect("a checkpoint always encodes");
        match self.trainer.other_envs() {
            None => codec::encode(CHECKPOINT_MAGIC, CHECKPOINT_VERSION, &body),
            Some(others) => {
                bincode::serialize_into(&mut body, &others).expect("a checkpoint always encodes");
                match &self.round {
                    None => codec::encode(CHECKPOINT_MAGIC, CHECKPOINT_VERSION_ENVS, &body),
                    Some(round) => {
                        bincode::serialize_into(&mut body, round)
                            .expect("a checkpoint always encodes");
                        codec::encode(CHECKPOINT_MAGIC, CHECKPOINT_VERSION_ROUND, &body)
                    }
                }
            }
        }
    }

    /// Decodes the bytes of a checkpoint as a resume does; `origin` names the file in errors.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Checkpoint, ExperimentError> {
        let bad = |message: &str| ExperimentError::BadRunFile {
            path: origin.display().to_string(),
            message: message.to_string(),
        };
        let versions = CHECKPOINT_VERSION..=CHECKPOINT_VERSION_ROUND;
        let (version, body) = codec::decode(bytes, CHECKPOINT_MAGIC, versions).map_err(|e| match e {
            FrameError::BadMagic => bad("not an evasion checkpoint"),
            FrameError::ShortHeader { .. } | FrameError::Truncated { .. } => {
                bad("truncated checkpoint")
            }
            FrameError::Version { found } => bad(&format!(
                "checkpoint format {found}, this build reads {CHECKPOINT_VERSION} to {CHECKPOINT_VERSION_ROUND}"
            )),
            FrameError::Checksum => bad("corrupt checkpoint (checksum mismatch)"),
        })?;
        let mut rest = body;
        let mut checkpoint: Checkpoint = bincode::deserialize_from(&mut rest)
            .map_err(|e| bad(&format!("cannot decode checkpoint: {e}")))?;
        if version >= CHECKPOINT_VERSION_ENVS {
            let others = bincode::deserialize_from(&mut rest).map_err(|e| {
                bad(&format!(
                    "cannot decode the checkpoint's other environments: {e}"
                ))
            })?;
            checkpoint.trainer = checkpoint
                .trainer
                .with_other_envs(others)
                .map_err(|message| bad(&message))?;
        }
        if version == CHECKPOINT_VERSION_ROUND {
            let round = bincode::deserialize_from(&mut rest).map_err(|e| {
                bad(&format!(
                    "cannot decode the checkpoint's round in progress: {e}"
                ))
            })?;
            checkpoint.round = Some(round);
        }
        // The frame vouches for the bytes, not for what they say.
        if !(checkpoint.wall_s.is_finite() && checkpoint.wall_s >= 0.0) {
            return Err(bad(&format!(
                "checkpoint wall_s must be finite and >= 0, got {}",
                checkpoint.wall_s
            )));
        }
        Ok(checkpoint)
    }

    /// The env step it was taken at.
    pub fn env_steps(&self) -> u64 {
        self.trainer.env_steps
    }

    /// The rows of `metrics.csv` it vouches for.
    pub fn metrics_rows(&self) -> u64 {
        self.metrics_rows
    }

    /// The environments its run trains on.
    pub fn envs(&self) -> usize {
        self.trainer.envs()
    }

    /// The checkpoint of run folder `dir`, if it has one.
    pub fn load(dir: &Path) -> Result<Option<Checkpoint>, ExperimentError> {
        let path = dir.join(CHECKPOINT_FILE);
        match fs::read(&path) {
            Ok(bytes) => Checkpoint::from_bytes(&bytes, &path).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(ExperimentError::io(&path, e)),
        }
    }
}

/// Syncs the rows and log lines so far, then replaces `checkpoint.bin` atomically.
pub(super) fn write_checkpoint(
    dir: &Path,
    trainer: &Trainer,
    files: &mut RunFiles,
    wall_s: f64,
    complete: bool,
) -> Result<(), ExperimentError> {
    files.sync()?;
    let ck = Checkpoint {
        trainer: trainer.state.clone(),
        learner: trainer.learner.checkpoint(),
        metrics_rows: files.metrics_rows,
        log_lines: files.log_lines,
        wall_s,
        complete,
        round: trainer.round_ahead(),
    };
    let path = dir.join(CHECKPOINT_FILE);
    write_atomic(&path, &ck.to_bytes()).map_err(|e| ExperimentError::io(&path, e))
}
