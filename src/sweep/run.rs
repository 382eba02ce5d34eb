//! Running a sweep: the trials of one shard on J threads sharing one runner, every finished trial
//! appended to `trials.jsonl` by a single writer as soon as it arrives.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use super::store::{self, Appender, Manifest};
use super::{Plan, RunnerError, Shard, SweepError, TrialRecord, TrialRunner};

/// How to run a sweep.
#[derive(Debug, Clone, Copy)]
pub struct SweepOptions {
    /// Worker threads (at least 1).
    pub jobs: usize,
    /// The slice of the plan to run.
    pub shard: Shard,
    /// Keep the trials already in the directory and run only the others.
    pub resume: bool,
}

/// Where a running sweep stands, for progress displays.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Trials finished in this run.
    pub done: u64,
    /// Trials this run has to do (its shard less those resumed).
    pub total: u64,
    /// Failed trials among `done`.
    pub failed: u64,
    /// Time since the run started.
    pub elapsed: Duration,
}

impl Progress {
    /// Estimated time left at the rate so far.
    pub fn eta(&self) -> Option<Duration> {
        (self.done > 0).then(|| self.elapsed.mul_f64((self.total - self.done) as f64 / self.done as f64))
    }
}

/// What a run did.
#[derive(Debug, Clone, Copy)]
pub struct RunStats {
    /// Trials run now.
    pub ran: u64,
    /// Trials of the shard already in the directory (resumed).
    pub resumed: u64,
    /// Wall-clock time of the run.
    pub wall: Duration,
}

/// The prepared state of one scenario instance (grid point × seed replica), built by the first
/// trial that needs it and dropped after the last one of this run.
struct Unit<P> {
    prepared: Option<Arc<P>>,
    left: u64,
}

/// Run the plan's trials of `opts.shard` into `dir` and sort `trials.jsonl` by trial id when all
/// have finished. `progress` is called on the calling thread once before the first trial and
/// after every trial. On a runner error
/// the workers stop, the trials finished so far stay in the directory (so `resume` can continue),
/// and the error is returned.
pub fn run<R: TrialRunner>(plan: &Plan, runner: &R, dir: &Path, opts: &SweepOptions, progress: &mut dyn FnMut(&Progress)) -> Result<RunStats, SweepError> {
    let start = Instant::now();
    let manifest = Manifest { plan: plan.clone(), shard: opts.shard };
    let scenarios = plan.scenarios()?;
    let done = store::prepare(dir, &manifest, opts.resume)?;
    let (total, shard) = (plan.trial_count(), opts.shard);
    let unit_of = |trial_id: u64| {
        let (p, seed, _) = plan.locate(trial_id).expect("the ids run are in the plan");
        p.id as usize * plan.seeds as usize + (seed.wrapping_sub(p.seed)) as usize
    };
    let mut units: Vec<Mutex<Unit<R::Prepared>>> = (0..plan.points.len() * plan.seeds as usize).map(|_| Mutex::new(Unit { prepared: None, left: 0 })).collect();
    let todo: Vec<u64> = (0..).map(|k| shard.nth_id(k)).take_while(|&id| id < total).filter(|id| !done.contains(id)).collect();
    for &id in &todo {
        units[unit_of(id)].get_mut().expect("not shared yet").left += 1;
    }
    let order = claim_order(&todo, unit_of, opts.jobs.max(1));
    let mut appender = Appender::open(dir, done.len() as u64)?;
    let next = AtomicU64::new(0);
    let stop = AtomicBool::new(false);
    let mut status = Progress { done: 0, total: todo.len() as u64, failed: 0, elapsed: Duration::ZERO };
    let mut first_error = None;
    progress(&status);
    std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel::<Result<TrialRecord, SweepError>>();
        for _ in 0..opts.jobs.max(1) {
            let tx = tx.clone();
            let (order, next, stop, scenarios, units) = (&order, &next, &stop, &scenarios, &units);
            s.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let Some(&trial_id) = order.get(next.fetch_add(1, Ordering::Relaxed) as usize) else {
                        break;
                    };
                    let (point, seed, trial) = plan.locate(trial_id).expect("the ids run are in the plan");
                    let unit = &units[unit_of(trial_id)];
                    let result = prepared(unit, || {
                        let mut scenario = scenarios[point.id as usize].clone();
                        scenario.spec.seed = seed;
                        runner.prepare(&scenario)
                    })
                    .and_then(|p| runner.run(&p, trial))
                    .map(|outcome| TrialRecord { trial_id, point: point.id, seed, trial, outcome, render: None })
                    .map_err(|error| SweepError::Runner { trial_id, error });
                    let mut u = unit.lock().unwrap_or_else(|e| e.into_inner());
                    u.left -= 1;
                    if u.left == 0 {
                        u.prepared = None;
                    }
                    drop(u);
                    if tx.send(result).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        // After a runner's error the workers stop, and the trials still in flight that finish are
        // written (a finished trial is never lost); after a write error nothing more is written.
        let mut write_failed = false;
        for result in rx {
            let written = match result {
                Ok(rec) if !write_failed => {
                    let failed = !rec.outcome.success;
                    appender.append(rec).map(|()| failed).inspect_err(|_| write_failed = true)
                }
                Ok(_) => continue,
                Err(e) => Err(e),
            };
            match written {
                Ok(failed) => {
                    status.done += 1;
                    status.failed += u64::from(failed);
                    status.elapsed = start.elapsed();
                    progress(&status);
                }
                Err(e) => {
                    stop.store(true, Ordering::Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    store::sort_trials(dir)?;
    Ok(RunStats { ran: status.done, resumed: done.len() as u64, wall: start.elapsed() })
}

/// The order in which the workers claim the trials `todo` (ascending ids, each scenario
/// instance's a contiguous run): `jobs` instances at a time, their trials interleaved, so that
/// each worker starts on an instance of its own and their setups are built side by side rather
/// than one after another while the other workers wait.
fn claim_order(todo: &[u64], unit_of: impl Fn(u64) -> usize, jobs: usize) -> Vec<u64> {
    let runs: Vec<&[u64]> = todo.chunk_by(|&a, &b| unit_of(a) == unit_of(b)).collect();
    let mut order = Vec::with_capacity(todo.len());
    for block in runs.chunks(jobs) {
        let longest = block.iter().map(|r| r.len()).max().unwrap_or(0);
        order.extend((0..longest).flat_map(|k| block.iter().filter_map(move |r| r.get(k).copied())));
    }
    order
}

/// The unit's prepared state, built now (under its lock, so only once) if it is not there.
fn prepared<P>(unit: &Mutex<Unit<P>>, build: impl FnOnce() -> Result<P, RunnerError>) -> Result<Arc<P>, RunnerError> {
    let mut u = unit.lock().unwrap_or_else(|e| e.into_inner());
    if u.prepared.is_none() {
        u.prepared = Some(Arc::new(build()?));
    }
    Ok(Arc::clone(u.prepared.as_ref().expect("just built")))
}

#[cfg(test)]
mod tests {
    use super::claim_order;

    #[test]
    fn workers_claim_the_first_trials_of_different_instances_first() {
        let unit = |id: u64| [0, 0, 0, 1, 1, 2, 2, 3][id as usize];
        let todo = [0, 1, 2, 3, 4, 5, 6, 7];
        assert_eq!(claim_order(&todo, unit, 2), [0, 3, 1, 4, 2, 5, 7, 6]);
        assert_eq!(claim_order(&todo, unit, 1), todo);
        assert_eq!(claim_order(&[1, 2, 6], unit, 3), [1, 6, 2]);
    }
}
