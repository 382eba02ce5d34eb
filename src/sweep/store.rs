//! The sweep directory on disk: the manifest, `trials.jsonl` (appended and flushed per trial,
//! checked and repaired on resume, sorted by trial id when a run ends), renders, and merging shard
//! directories into one.
//!
//! Nothing recorded is lost: a record is one line written by one `write`; a last line without its
//! newline (torn by a kill in the middle of that write) is not a record, for resume, merge and
//! report alike, and resume cuts it off and runs its trial again; a record that cannot be written
//! (a full disk, a file-size limit) is cut off again, so the file keeps exactly the records before
//! it; files that are rewritten whole (the manifest, the sorted records) go through a temporary
//! file and a rename, so that a failure leaves the old file.

use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Plan, Shard, SweepError, TrialRecord, files, io};

/// What `sweep.json` holds: the plan and which slice of it this directory runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep's plan.
    pub plan: Plan,
    /// The slice; `1/1` for a whole (or merged) sweep.
    pub shard: Shard,
}

impl Manifest {
    /// Whether two manifests describe the same plan (the shard aside).
    fn same_plan(&self, other: &Manifest) -> bool {
        serde_json::to_value(&self.plan).ok() == serde_json::to_value(&other.plan).ok()
    }
}

/// The path of a trial's render, relative to the sweep directory.
pub fn render_path(trial_id: u64) -> String {
    format!("{}/trial-{trial_id}.png", files::RENDERS)
}

/// A sweep directory's file, which must be a regular file (not a device that reads forever).
fn read_file(path: &Path) -> Result<Vec<u8>, SweepError> {
    let md = fs::metadata(path).map_err(io(path))?;
    if !md.is_file() {
        return Err(SweepError::Corrupt { path: path.to_path_buf(), line: None, problem: "not a regular file".into() });
    }
    fs::read(path).map_err(io(path))
}

/// Read `DIR/sweep.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, SweepError> {
    let path = dir.join(files::MANIFEST);
    let text = String::from_utf8(read_file(&path)?).map_err(|e| SweepError::Corrupt { path: path.clone(), line: None, problem: e.to_string() })?;
    serde_json::from_str(&text).map_err(|e| SweepError::Corrupt { path, line: Some(e.line()), problem: e.to_string() })
}

/// Write `DIR/sweep.json` unless it already says the same.
fn write_manifest(dir: &Path, m: &Manifest) -> Result<(), SweepError> {
    let path = dir.join(files::MANIFEST);
    let text = serde_json::to_string_pretty(m).expect("a manifest serialises") + "\n";
    if read_file(&path).is_ok_and(|old| old == text.as_bytes()) {
        return Ok(());
    }
    write_replacing(&path, text.as_bytes())
}

/// Write `path` whole through a temporary file and a rename: a failure (or a kill) leaves the old
/// file as it was, and no temporary file.
fn write_replacing(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    let tmp = path.with_file_name(name);
    if let Err(e) = fs::write(&tmp, bytes) {
        let _ = fs::remove_file(&tmp);
        return Err(io(&tmp)(e));
    }
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io(path)(e)
    })
}

/// The complete lines of a `trials.jsonl` with their parsed records, and the byte length of the
/// complete part (a last line without its newline is torn: a kill cut it short).
fn read_lines(path: &Path) -> Result<(Vec<(TrialRecord, String)>, usize), SweepError> {
    let bytes = match read_file(path) {
        Ok(b) => b,
        Err(SweepError::Io { error, .. }) if error.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), 0)),
        Err(e) => return Err(e),
    };
    let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let text = std::str::from_utf8(&bytes[..complete]).map_err(|e| SweepError::Corrupt { path: path.to_path_buf(), line: None, problem: e.to_string() })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let corrupt = |problem: String| SweepError::Corrupt { path: path.to_path_buf(), line: Some(i + 1), problem };
        let rec: TrialRecord = serde_json::from_str(line).map_err(|e| corrupt(e.to_string()))?;
        // The only render a record names is its own, inside the directory (merge copies it,
        // report reads it).
        if let Some(render) = rec.render.as_ref().filter(|r| **r != render_path(rec.trial_id)) {
            return Err(corrupt(format!("trial {} names the render `{render}`; expected `{}`", rec.trial_id, render_path(rec.trial_id))));
        }
        out.push((rec, line.to_string()));
    }
    Ok((out, complete))
}

/// The records of a sweep directory, sorted by trial id (a torn last line is left out).
pub fn read_records(dir: &Path) -> Result<Vec<TrialRecord>, SweepError> {
    let (mut lines, _) = read_lines(&dir.join(files::TRIALS))?;
    lines.sort_by_key(|(r, _)| r.trial_id);
    Ok(lines.into_iter().map(|(r, _)| r).collect())
}

/// Check that every record belongs to the plan and the shard, and that no id repeats.
fn check_ids<'a>(path: &Path, m: &Manifest, ids: impl Iterator<Item = &'a TrialRecord>) -> Result<(), SweepError> {
    let mut seen = std::collections::HashSet::new();
    for r in ids {
        let problem = match m.plan.locate(r.trial_id) {
            None => "is not in the plan",
            Some(_) if !m.shard.contains(r.trial_id) => "is not in this shard",
            Some((p, seed, trial)) if p.id != r.point || seed != r.seed || trial != r.trial => "does not match its grid point, seed or trial index",
            Some(_) if !seen.insert(r.trial_id) => "appears twice",
            Some(_) => continue,
        };
        return Err(SweepError::Corrupt { path: path.to_path_buf(), line: None, problem: format!("trial {} {problem}", r.trial_id) });
    }
    Ok(())
}

/// Make `dir` ready for a run of `m` and return the ids of the trials already there. Without
/// `resume`, a directory with results is refused; with it, the manifest must match, and a torn last
/// line is cut off so that appending continues cleanly.
pub(super) fn prepare(dir: &Path, m: &Manifest, resume: bool) -> Result<std::collections::BTreeSet<u64>, SweepError> {
    let unwritable = |error| SweepError::Unwritable { dir: dir.to_path_buf(), error };
    fs::create_dir_all(dir.join(files::RENDERS)).map_err(unwritable)?;
    let trials = dir.join(files::TRIALS);
    let in_use = |problem: &str| SweepError::OutputInUse { dir: dir.to_path_buf(), problem: problem.to_string() };
    let has_results = fs::metadata(&trials).is_ok_and(|md| md.len() > 0);
    if has_results && !resume {
        return Err(in_use("holds the results of a sweep; pass --resume to continue it, or choose another --out"));
    }
    if has_results {
        let old = read_manifest(dir)?;
        if !old.same_plan(m) || old.shard != m.shard {
            return Err(in_use("holds a different sweep (scenarios, --set, --seeds or --shard differ); choose another --out"));
        }
    }
    write_manifest(dir, m).map_err(|e| match e {
        SweepError::Io { error, .. } => unwritable(error),
        other => other,
    })?;
    let (lines, complete) = read_lines(&trials)?;
    if fs::metadata(&trials).is_ok_and(|md| md.len() as usize != complete) {
        OpenOptions::new().write(true).open(&trials).and_then(|f| f.set_len(complete as u64)).map_err(unwritable)?;
    }
    check_ids(&trials, m, lines.iter().map(|(r, _)| r))?;
    Ok(lines.into_iter().map(|(r, _)| r.trial_id).collect())
}

/// Appends records to `trials.jsonl`, one `write` and flush per trial.
pub(super) struct Appender {
    dir: PathBuf,
    file: File,
    /// The file's length after the last record written.
    len: u64,
    /// Records in the file.
    records: u64,
}

impl Appender {
    /// Open `DIR/trials.jsonl`, which holds `records` records, for appending.
    pub(super) fn open(dir: &Path, records: u64) -> Result<Appender, SweepError> {
        let path = dir.join(files::TRIALS);
        let unwritable = |error| SweepError::Unwritable { dir: dir.to_path_buf(), error };
        let file = OpenOptions::new().create(true).append(true).open(&path).map_err(unwritable)?;
        let len = file.metadata().map_err(unwritable)?.len();
        Ok(Appender { dir: dir.to_path_buf(), file, len, records })
    }

    /// Write the record's render (if any) and then the record. When either cannot be written,
    /// what was written of them is removed again and the file holds the records before it.
    pub(super) fn append(&mut self, mut rec: TrialRecord) -> Result<(), SweepError> {
        let trial_id = rec.trial_id;
        let not_recorded = |path: PathBuf, error, records| SweepError::NotRecorded { path, trial_id, records, error };
        if let Some(png) = rec.outcome.render_png.take() {
            let rel = render_path(trial_id);
            let path = self.dir.join(&rel);
            if let Err(e) = fs::write(&path, png) {
                let _ = fs::remove_file(&path);
                return Err(not_recorded(path, e, self.records));
            }
            rec.render = Some(rel);
        }
        let mut line = serde_json::to_string(&rec).expect("a record serialises");
        line.push('\n');
        if let Err(e) = self.file.write_all(line.as_bytes()).and_then(|_| self.file.flush()) {
            let _ = self.file.set_len(self.len);
            if let Some(rel) = &rec.render {
                let _ = fs::remove_file(self.dir.join(rel));
            }
            return Err(not_recorded(self.dir.join(files::TRIALS), e, self.records));
        }
        self.len += line.len() as u64;
        self.records += 1;
        Ok(())
    }
}

/// Rewrite `trials.jsonl` sorted by trial id (through a temporary file and a rename, so a kill
/// leaves either the old or the new file).
pub(super) fn sort_trials(dir: &Path) -> Result<(), SweepError> {
    let path = dir.join(files::TRIALS);
    let (mut lines, _) = read_lines(&path)?;
    lines.sort_by_key(|(r, _)| r.trial_id);
    write_lines(&path, lines.iter().map(|(_, l)| l.as_str()))
}

fn write_lines<'a>(path: &Path, lines: impl Iterator<Item = &'a str>) -> Result<(), SweepError> {
    let mut text = String::new();
    for l in lines {
        text.push_str(l);
        text.push('\n');
    }
    write_replacing(path, text.as_bytes())
}

/// Merge shard directories into `out`: the same manifest, `trials.jsonl` (sorted by trial id) and
/// renders that the unsharded sweep gives. The inputs must share one plan; a trial found in two
/// inputs must be identical in both. Returns the merged manifest and the number of planned trials
/// that no input had.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(Manifest, u64), SweepError> {
    let first = dirs.first().ok_or_else(|| SweepError::Mismatch { dir: out.to_path_buf(), problem: "no directory to merge".into() })?;
    let merged = Manifest { plan: read_manifest(first)?.plan, shard: Shard::ALL };
    let trials_out = out.join(files::TRIALS);
    if fs::metadata(&trials_out).is_ok_and(|md| md.len() > 0) {
        return Err(SweepError::OutputInUse { dir: out.to_path_buf(), problem: "already holds results; choose an empty --out".into() });
    }
    let mut all: BTreeMap<u64, (String, PathBuf, Option<String>)> = BTreeMap::new();
    for dir in dirs {
        let m = read_manifest(dir)?;
        if !m.same_plan(&merged) {
            return Err(SweepError::Mismatch { dir: dir.clone(), problem: format!("its plan differs from that of {}", first.display()) });
        }
        let path = dir.join(files::TRIALS);
        let (lines, _) = read_lines(&path)?;
        check_ids(&path, &m, lines.iter().map(|(r, _)| r))?;
        for (rec, line) in lines {
            if let Some((other, other_dir, _)) = all.get(&rec.trial_id) {
                if *other != line {
                    return Err(SweepError::Mismatch { dir: dir.clone(), problem: format!("trial {} differs from the one in {}", rec.trial_id, other_dir.display()) });
                }
                continue;
            }
            all.insert(rec.trial_id, (line, dir.clone(), rec.render));
        }
    }
    fs::create_dir_all(out.join(files::RENDERS)).map_err(io(out))?;
    write_manifest(out, &merged)?;
    for (_, dir, render) in all.values() {
        if let Some(rel) = render {
            let (from, to) = (dir.join(rel), out.join(rel));
            if from != to {
                fs::copy(&from, &to).map_err(io(&from))?;
            }
        }
    }
    write_lines(&trials_out, all.values().map(|(l, _, _)| l.as_str()))?;
    Ok((merged.clone(), merged.plan.trial_count() - all.len() as u64))
}
