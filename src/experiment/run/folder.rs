//! The run folder: its name, whether it holds this run, and the append-only `metrics.csv` and
//! `log.txt` whose rows a checkpoint vouches for.

use super::*;

/// The default folder of a new run under `root`: `<scenario>__<agent>__<seed>__<UTC time>`,
/// with `_2`, `_3`, ... appended if that name is taken.
pub fn default_run_dir(root: &Path, config: &RunConfig) -> PathBuf {
    let base = format!(
        "{}__{}__{}__{}",
        config.scenario.name,
        config.label(),
        config.run.seed,
        crate::experiment::utc_stamp(std::time::SystemTime::now())
    );
    let mut dir = root.join(&base);
    let mut k = 2;
    while dir.exists() {
        dir = root.join(format!("{base}_{k}"));
        k += 1;
    }
    dir
}

/// What a folder holds, as far as a new run in it is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Nothing (missing or empty): the run can start there.
    Nothing,
    /// The same run (finished or not).
    SameRun,
}

/// Checks whether `config` can live in `dir`: refuses a folder that holds a different run or other
/// files, so nothing already written is overwritten.
pub fn check_dir(dir: &Path, config: &RunConfig) -> Result<Existing, ExperimentError> {
    if !dir.exists() {
        return Ok(Existing::Nothing);
    }
    if !dir.is_dir() {
        return Err(ExperimentError::NotEmpty(dir.display().to_string()));
    }
    if dir.join(CONFIG_FILE).exists() {
        let there = RunConfig::load(dir)?;
        return match there.difference(config) {
            None => Ok(Existing::SameRun),
            Some(difference) => Err(ExperimentError::OtherRunExists {
                dir: dir.display().to_string(),
                difference,
            }),
        };
    }
    let mut entries = fs::read_dir(dir).map_err(|e| ExperimentError::io(dir, e))?;
    if entries.next().is_some() {
        return Err(ExperimentError::NotEmpty(dir.display().to_string()));
    }
    Ok(Existing::Nothing)
}

/// Creates run folder `dir` for `config` (writes `config.toml`), refusing any folder that already
/// holds something — the same run included, which is continued with `--resume` instead.
pub fn create_run(dir: &Path, config: &RunConfig) -> Result<(), ExperimentError> {
    match check_dir(dir, config)? {
        Existing::SameRun => Err(ExperimentError::SameRunExists(dir.display().to_string())),
        Existing::Nothing => write_config(dir, config),
    }
}

/// Writes `config.toml` into `dir` (created if missing), checking that it reads back identically,
/// so a resume sees exactly the settings the run started with.
pub(crate) fn write_config(dir: &Path, config: &RunConfig) -> Result<(), ExperimentError> {
    fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
    let path = dir.join(CONFIG_FILE);
    let text = config.to_toml();
    let back = RunConfig::from_toml(&text, &path.display().to_string())?;
    if back != *config {
        return Err(ExperimentError::BadRunFile {
            path: path.display().to_string(),
            message: "the resolved config does not survive a TOML round trip".into(),
        });
    }
    write_atomic(&path, text.as_bytes()).map_err(|e| ExperimentError::io(&path, e))
}

/// The header line of `metrics.csv`, in [`EpisodeRecord`]'s field order.
pub const METRICS_HEADER: &str =
    "episode,env_steps,return,length,outcome,epsilon,td_loss,q_mean,phase,wall_s";

/// The row of a finished episode, with the training wall time at its end to the millisecond.
pub(super) fn stamped(record: EpisodeRecord, wall_s: f64) -> EpisodeRecord {
    EpisodeRecord {
        wall_s: (wall_s * 1000.0).round() / 1000.0,
        ..record
    }
}

/// Reads a run's `metrics.csv`; every row's values are checked ([`row_problem`]).
pub fn read_metrics(path: &Path) -> Result<Vec<EpisodeRecord>, ExperimentError> {
    let bad = |message: String| ExperimentError::BadRunFile {
        path: path.display().to_string(),
        message,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let records = reader
        .deserialize()
        .collect::<Result<Vec<EpisodeRecord>, _>>()
        .map_err(|e| bad(e.to_string()))?;
    check_rows(&records).map_err(bad)?;
    Ok(records)
}

/// What makes a metrics row one no episode can have, if anything: epsilon outside [0, 1], a
/// return that is not finite, a wall time that is not finite or below 0. (TD loss and mean Q are
/// what the learner reported and may be anything, a diverged run's included.)
fn row_problem(r: &EpisodeRecord) -> Option<String> {
    if !(0.0..=1.0).contains(&r.epsilon) {
        return Some(format!("epsilon must be in [0, 1], got {}", r.epsilon));
    }
    if !r.episode_return.is_finite() {
        return Some(format!("return must be finite, got {}", r.episode_return));
    }
    if !(r.wall_s.is_finite() && r.wall_s >= 0.0) {
        return Some(format!("wall_s must be finite and >= 0, got {}", r.wall_s));
    }
    None
}

/// The first row with a [`row_problem`], named by its row number (1: the first after the header).
fn check_rows(records: &[EpisodeRecord]) -> Result<(), String> {
    match records
        .iter()
        .enumerate()
        .find_map(|(i, r)| row_problem(r).map(|p| (i, p)))
    {
        Some((i, problem)) => Err(format!("row {}: {problem}", i + 1)),
        None => Ok(()),
    }
}

/// Whether run folder `dir` holds a finished run.
pub fn is_finished(dir: &Path) -> bool {
    dir.join(POLICY_FILE).is_file()
        && Checkpoint::load(dir)
            .ok()
            .flatten()
            .is_some_and(|c| c.complete)
}

/// Appends to `metrics.csv` and `log.txt`, counting what it wrote.
pub(super) struct RunFiles {
    pub(super) dir: PathBuf,
    pub(super) metrics: csv::Writer<File>,
    pub(super) metrics_rows: u64,
    pub(super) log: File,
    pub(super) log_lines: u64,
}

impl RunFiles {
    pub(super) fn open(
        dir: &Path,
        metrics_rows: u64,
        log_lines: u64,
    ) -> Result<RunFiles, ExperimentError> {
        let append = |name: &str| {
            let path = dir.join(name);
            OpenOptions::new()
                .append(true)
                .create(true)
                .open(&path)
                .map_err(|e| ExperimentError::io(&path, e))
        };
        Ok(RunFiles {
            dir: dir.to_path_buf(),
            metrics: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(append(METRICS_FILE)?),
            metrics_rows,
            log: append(LOG_FILE)?,
            log_lines,
        })
    }

    pub(super) fn row(&mut self, row: &EpisodeRecord) -> Result<(), ExperimentError> {
        self.metrics
            .serialize(row)
            .map_err(|e| self.metrics_error(std::io::Error::other(e)))?;
        self.metrics_rows += 1;
        Ok(())
    }

    pub(super) fn log(&mut self, line: &str) -> Result<(), ExperimentError> {
        let path = self.dir.join(LOG_FILE);
        let now = crate::experiment::utc_stamp(std::time::SystemTime::now());
        writeln!(self.log, "{now} {line}").map_err(|e| ExperimentError::io(&path, e))?;
        self.log_lines += 1;
        Ok(())
    }

    pub(super) fn metrics_error(&self, e: std::io::Error) -> ExperimentError {
        ExperimentError::io(&self.dir.join(METRICS_FILE), e)
    }

    /// Puts every row and line written so far on disk, before a checkpoint vouches for them.
    pub(super) fn sync(&mut self) -> Result<(), ExperimentError> {
        self.metrics.flush().map_err(|e| self.metrics_error(e))?;
        self.metrics
            .get_ref()
            .sync_data()
            .map_err(|e| self.metrics_error(e))?;
        let path = self.dir.join(LOG_FILE);
        self.log
            .sync_data()
            .map_err(|e| ExperimentError::io(&path, e))
    }
}

/// The byte length of the first `keep` lines of `text` (after its header line if `header`): the
/// part a checkpoint vouches for. Refuses a text with fewer whole lines.
pub(super) fn vouched_len(
    text: &[u8],
    keep: u64,
    header: bool,
    path: &Path,
) -> Result<usize, ExperimentError> {
    let want = keep as usize + usize::from(header);
    let mut end = 0;
    for _ in 0..want {
        match text[end..].iter().position(|&b| b == b'\n') {
            Some(i) => end += i + 1,
            None => {
                return Err(ExperimentError::BadRunFile {
                    path: path.display().to_string(),
                    message: format!(
                        "has fewer lines than the checkpoint records ({keep}{})",
                        if header { " rows" } else { "" }
                    ),
                })
            }
        }
    }
    Ok(end)
}

/// Reads the rows of `metrics.csv` that a checkpoint taken at `env_steps` vouches for (the first
/// `rows`) and checks them: the header, rows that parse, episodes numbered 0, 1, ... whose env
/// steps add up their lengths and stay within `env_steps`. On `envs` > 1 environments episodes
/// overlap, so a row's env steps are only at least the lengths so far, and never fewer than the
/// row before's. Returns the rows and the bytes they span (header included); nothing is written,
/// so a damaged file is refused before anything is cut.
pub fn read_vouched_metrics(
    path: &Path,
    rows: u64,
    env_steps: u64,
    envs: usize,
) -> Result<(Vec<EpisodeRecord>, usize), ExperimentError> {
    let bad = |message: String| ExperimentError::BadRunFile {
        path: path.display().to_string(),
        message,
    };
    let text = fs::read(path).map_err(|e| ExperimentError::io(path, e))?;
    let header = format!("{METRICS_HEADER}\n");
    if !text.starts_with(header.as_bytes()) {
        return Err(bad(format!("the first line is not `{METRICS_HEADER}`")));
    }
    let end = vouched_len(&text, rows, true, path)?;
    let records = csv::Reader::from_reader(&text[..end])
        .deserialize()
        .collect::<Result<Vec<EpisodeRecord>, _>>()
        .map_err(|e| bad(e.to_string().replace('\n', " ")))?;
    if records.len() as u64 != rows {
        return Err(bad(format!(
            "holds {} rows where the checkpoint records {rows}",
            records.len()
        )));
    }
    check_rows(&records).map_err(bad)?;
    let mut steps = 0u64;
    let mut previous = 0u64;
    for (i, r) in records.iter().enumerate() {
        steps += u64::from(r.length);
        let follows = if envs == 1 {
            r.env_steps == steps
        } else {
            r.env_steps >= steps && r.env_steps >= previous
        };
        previous = r.env_steps;
        if r.episode != i as u64 || !follows || r.env_steps > env_steps {
            return Err(bad(format!(
                "row {} (episode {}, env step {}, length {}) does not follow the rows before it or the checkpoint at env step {env_steps}",
                i + 1,
                r.episode,
                r.env_steps,
                r.length
            )));
        }
    }
    Ok((records, end))
}

/// Cuts the file at `path`, whose content is `text`, to its first `len` bytes (atomically).
pub(super) fn cut_to(path: &Path, text: &[u8], len: usize) -> Result<(), ExperimentError> {
    if len < text.len() {
        write_atomic(path, &text[..len]).map_err(|e| ExperimentError::io(path, e))?;
    }
    Ok(())
}

/// Loads the final policy of a finished run.
pub fn load_policy(dir: &Path) -> Result<PolicyFile, ExperimentError> {
    Ok(PolicyFile::load(&dir.join(POLICY_FILE))?)
}
