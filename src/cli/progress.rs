//! Progress of long work (`run`, `sweep`, and any command that runs many trials) on stderr: a
//! progress bar with the trials done, the successes so far, the rate and the time left when stderr
//! is a terminal; one summary line every few seconds when it is not (CI logs); never both, and
//! nothing with `--quiet`.
//!
//! ```ignore
//! let mut progress = TrialProgress::new("validate", total, args.quiet);
//! for trial in .. { /* … */ progress.update(done, successes); }
//! progress.finish();
//! ```

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

/// How often a summary line is written when stderr is not a terminal.
pub const LINE_INTERVAL: Duration = Duration::from_secs(5);

/// Where progress goes.
enum Output {
    /// A redrawn bar on the terminal.
    Bar(ProgressBar),
    /// Plain summary lines: when the last was written, and how many trials it counted.
    Lines(Option<(Instant, u64)>),
    /// Nothing.
    Quiet,
}

/// The progress of `total` trials, shown on stderr as a bar or as lines (see the module).
pub struct TrialProgress {
    label: String,
    total: u64,
    done: u64,
    successes: u64,
    started: Instant,
    output: Output,
}

impl TrialProgress {
    /// Progress of `total` trials labelled `label` (the command): a bar when stderr is a
    /// terminal, lines when not, nothing when `quiet`.
    pub fn new(label: &str, total: u64, quiet: bool) -> TrialProgress {
        let output = if quiet {
            Output::Quiet
        } else if std::io::stderr().is_terminal() {
            let style = ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} trials, {msg}, {rate}, ETA {eta} ")
                .expect("a valid template")
                .with_key("rate", |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{:.2} trials/s", state.per_sec());
                })
                .progress_chars("#>-");
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr()).with_style(style).with_prefix(label.to_string()).with_message("0 successes");
            bar.enable_steady_tick(Duration::from_millis(500));
            Output::Bar(bar)
        } else {
            Output::Lines(None)
        };
        TrialProgress { label: label.to_string(), total, done: 0, successes: 0, started: Instant::now(), output }
    }

    /// `done` trials have finished, `successes` of them successfully.
    pub fn update(&mut self, done: u64, successes: u64) {
        (self.done, self.successes) = (done, successes);
        match &mut self.output {
            Output::Bar(bar) => {
                bar.set_message(format!("{successes} successes"));
                bar.set_position(done);
            }
            Output::Lines(last) => {
                if last.is_none_or(|(t, _)| t.elapsed() >= LINE_INTERVAL) {
                    *last = Some((Instant::now(), done));
                    let line = self.summary_line();
                    let _ = writeln!(std::io::stderr().lock(), "{line}");
                }
            }
            Output::Quiet => {}
        }
    }

    /// A note (such as a failed trial's cause) printed above the bar or between the lines;
    /// nothing when quiet.
    pub fn note(&self, line: &str) {
        match &self.output {
            Output::Bar(bar) => bar.println(line),
            Output::Lines(_) => {
                let _ = writeln!(std::io::stderr().lock(), "{line}");
            }
            Output::Quiet => {}
        }
    }

    /// The work is over: the bar stays at its final state; lines end with a last summary.
    pub fn finish(&mut self) {
        match &mut self.output {
            Output::Bar(bar) => bar.finish(),
            Output::Lines(last) => {
                if last.is_none_or(|(_, counted)| counted != self.done) {
                    let line = self.summary_line();
                    let _ = writeln!(std::io::stderr().lock(), "{line}");
                }
            }
            Output::Quiet => {}
        }
        self.output = Output::Quiet;
    }

    /// `sweep: 12/40 trials, 11 successes, 2.4 trials/s, ETA 12 s`.
    fn summary_line(&self) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = self.done as f64 / elapsed.max(1e-9);
        let eta = if self.done == 0 { "?".to_string() } else { format!("{:.0} s", (self.total - self.done.min(self.total)) as f64 / rate) };
        format!("{}: {}/{} trials, {} successes, {rate:.2} trials/s, ETA {eta}", self.label, self.done, self.total, self.successes)
    }
}

impl Drop for TrialProgress {
    /// A bar left by an error is abandoned where it stood, so the error prints below it.
    fn drop(&mut self) {
        if let Output::Bar(bar) = &self.output {
            bar.abandon();
        }
    }
}
