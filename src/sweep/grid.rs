//! The grid: `--set KEY=V1,V2,...` axes over any scenario key by its dotted path, expanded into the
//! cartesian product of their values for every scenario, each point a validated scenario.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::SweepError;
use crate::scenario::{Acceptance, InputError, Scenario};

/// One `--set` axis: a dotted scenario key and the values it takes, as written (TOML values; a
/// bare word is a string).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The dotted path, e.g. `placement.angle_deg` or `cameras.online.position_mm[1]`.
    pub key: String,
    /// The values, in the order given.
    pub values: Vec<String>,
}

impl FromStr for Axis {
    type Err = SweepError;

    /// Parse `KEY=V1,V2,...`; commas inside brackets or quotes do not split values.
    fn from_str(arg: &str) -> Result<Axis, SweepError> {
        let bad = |problem: &str| SweepError::BadSet { arg: arg.to_string(), problem: problem.to_string() };
        let (key, values) = arg.split_once('=').ok_or_else(|| bad("there is no `=`"))?;
        let key = key.trim();
        if key.is_empty() {
            return Err(bad("the key is empty"));
        }
        let values = split_values(values);
        if values.iter().any(|v| v.is_empty()) {
            return Err(bad("a value is empty"));
        }
        Ok(Axis { key: key.to_string(), values })
    }
}

/// Split at commas that are not inside `[...]`, `{...}` or quotes.
fn split_values(s: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None);
    for c in s.chars() {
        match (c, quote) {
            ('"' | '\'', None) => quote = Some(c),
            (q, Some(open)) if q == open => quote = None,
            ('[' | '{', None) => depth += 1,
            (']' | '}', None) => depth -= 1,
            (',', None) if depth == 0 => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out
}

/// A scenario file of the sweep, with its text as it was read (kept for resuming, merging and the
/// report's copy of it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioSource {
    /// The path as given; frame names resolve against its folder.
    pub path: PathBuf,
    /// The file's text.
    pub text: String,
}

impl ScenarioSource {
    /// Read a scenario file.
    pub fn read(path: &Path) -> Result<ScenarioSource, SweepError> {
        let text = crate::scenario::error::read_text(path)?;
        Ok(ScenarioSource { path: path.to_path_buf(), text })
    }

    fn base_dir(&self) -> &Path {
        self.path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
    }

    fn load(&self) -> Result<Scenario, SweepError> {
        Ok(Scenario::parse(&self.path, &self.text, self.base_dir())?)
    }
}

/// One point of the grid: a scenario with one value of every axis.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GridPoint {
    /// Its id: its index in [`Plan::points`].
    pub id: u32,
    /// Index of its scenario in [`Plan::scenarios`].
    pub scenario: u32,
    /// The scenario's name.
    pub name: String,
    /// The assignments `(key, value)`, in axis order.
    pub set: Vec<(String, String)>,
    /// The point's scenario seed; seed replica `r` runs with `seed + r`.
    pub seed: u64,
    /// Trials per seed replica.
    pub trials: u32,
    /// The global id of its first trial; its trials are consecutive.
    pub first_trial_id: u64,
    /// The thresholds the point must meet.
    pub acceptance: Acceptance,
}

/// The whole sweep: scenarios × grid points × seed replicas × trials, each trial with a global id.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    /// The scenario files.
    pub scenarios: Vec<ScenarioSource>,
    /// The `--set` axes.
    pub axes: Vec<Axis>,
    /// Seed replicas per grid point.
    pub seeds: u32,
    /// The grid points, scenario by scenario, the last axis varying fastest.
    pub points: Vec<GridPoint>,
}

impl Plan {
    /// Expand the grid and validate every point's scenario.
    pub fn new(scenarios: Vec<ScenarioSource>, axes: Vec<Axis>, seeds: u32) -> Result<Plan, SweepError> {
        if seeds == 0 {
            return Err(SweepError::BadPlan { problem: "--seeds must be at least 1".into() });
        }
        let mut points = Vec::new();
        let mut next_id = 0u64;
        for (si, src) in scenarios.iter().enumerate() {
            let base = src.load()?;
            let paths = scenario_paths(&base);
            for axis in &axes {
                check_key(&axis.key, &paths)?;
            }
            let combos: usize = axes.iter().map(|a| a.values.len()).product();
            for c in 0..combos {
                let mut rest = c;
                let mut set = vec![(String::new(), String::new()); axes.len()];
                for (i, axis) in axes.iter().enumerate().rev() {
                    set[i] = (axis.key.clone(), axis.values[rest % axis.values.len()].clone());
                    rest /= axis.values.len();
                }
                let s = point_scenario(src, &base, &set)?;
                let id = u32::try_from(points.len()).map_err(|_| SweepError::BadPlan { problem: "the grid has more than 2^32 points".into() })?;
                points.push(GridPoint { id, scenario: si as u32, name: s.spec.name.clone(), set, seed: s.spec.seed, trials: s.spec.trials, first_trial_id: next_id, acceptance: s.spec.acceptance.clone() });
                next_id += u64::from(seeds) * u64::from(s.spec.trials);
            }
        }
        Ok(Plan { scenarios, axes, seeds, points })
    }

    /// Number of trials in the whole plan.
    pub fn trial_count(&self) -> u64 {
        self.points.last().map_or(0, |p| p.first_trial_id + self.point_trials(p))
    }

    /// Number of trials of a point (over all its seed replicas).
    pub fn point_trials(&self, p: &GridPoint) -> u64 {
        u64::from(self.seeds) * u64::from(p.trials)
    }

    /// The grid point, scenario seed and trial index of a trial id, or `None` outside the plan.
    pub fn locate(&self, trial_id: u64) -> Option<(&GridPoint, u64, u64)> {
        let i = self.points.partition_point(|p| p.first_trial_id <= trial_id).checked_sub(1)?;
        let p = &self.points[i];
        let k = trial_id - p.first_trial_id;
        (k < self.point_trials(p)).then(|| (p, p.seed.wrapping_add(k / u64::from(p.trials)), k % u64::from(p.trials)))
    }

    /// The validated scenario of every grid point, in point order.
    pub fn scenarios(&self) -> Result<Vec<Scenario>, SweepError> {
        let bases = self.scenarios.iter().map(ScenarioSource::load).collect::<Result<Vec<_>, _>>()?;
        self.points.iter().map(|p| point_scenario(&self.scenarios[p.scenario as usize], &bases[p.scenario as usize], &p.set)).collect()
    }
}

/// Every key of a scenario by dotted path (arrays also element by element, `key[i]`), sorted.
pub fn scenario_paths(scenario: &Scenario) -> Vec<String> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in table {
            let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            match v {
                toml::Value::Table(t) => walk(&path, t, out),
                toml::Value::Array(items) => {
                    out.extend((0..items.len()).map(|i| format!("{path}[{i}]")));
                    out.push(path);
                }
                _ => out.push(path),
            }
        }
    }
    let mut out = Vec::new();
    if let Ok(toml::Value::Table(t)) = toml::Value::try_from(&scenario.spec) {
        walk("", &t, &mut out);
    }
    out.sort();
    out
}

/// An error unless `key` is one of `paths`; the error lists the closest paths by edit distance
/// (and those ending in the same field name).
fn check_key(key: &str, paths: &[String]) -> Result<(), SweepError> {
    if paths.iter().any(|p| p == key) {
        return Ok(());
    }
    let leaf = |p: &str| p.rsplit('.').next().unwrap_or(p).to_string();
    let limit = (key.len() / 3).max(2);
    let mut close: Vec<(usize, &String)> = paths.iter().map(|p| (strsim::levenshtein(key, p), p)).filter(|(d, p)| *d <= limit || leaf(p) == leaf(key)).collect();
    close.sort();
    Err(SweepError::UnknownKey { key: key.to_string(), suggestions: close.into_iter().take(5).map(|(_, p)| p.clone()).collect() })
}

/// A value as written on the command line: a TOML value, or else a bare string.
fn parse_value(text: &str) -> toml::Value {
    format!("v = {text}").parse::<toml::Table>().ok().and_then(|mut t| t.remove("v")).unwrap_or_else(|| toml::Value::String(text.to_string()))
}

/// Set `path` (`a.b`, `a.b[2]`) in `root`; a scalar given for an array becomes a one-element array.
fn set_path(root: &mut toml::Value, path: &str, value: toml::Value) -> Option<()> {
    let mut cur = root;
    for part in path.split('.') {
        let (key, index) = match part.split_once('[') {
            Some((k, rest)) => (k, Some(rest.strip_suffix(']')?.parse::<usize>().ok()?)),
            None => (part, None),
        };
        cur = cur.as_table_mut()?.get_mut(key)?;
        if let Some(i) = index {
            cur = cur.as_array_mut()?.get_mut(i)?;
        }
    }
    *cur = match (&*cur, value) {
        (toml::Value::Array(_), v @ toml::Value::Array(_)) => v,
        (toml::Value::Array(_), v) => toml::Value::Array(vec![v]),
        (_, v) => v,
    };
    Some(())
}

/// The scenario of one grid point: `base` with the assignments applied, re-validated.
fn point_scenario(src: &ScenarioSource, base: &Scenario, set: &[(String, String)]) -> Result<Scenario, SweepError> {
    if set.is_empty() {
        return Ok(base.clone());
    }
    let assignment = set.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ");
    let invalid = |problem: String| SweepError::InvalidPoint { scenario: src.path.clone(), assignment: assignment.clone(), problem };
    let mut value = toml::Value::try_from(&base.spec).map_err(|e| invalid(e.to_string()))?;
    for (k, v) in set {
        set_path(&mut value, k, parse_value(v)).ok_or_else(|| invalid(format!("cannot set `{k}`")))?;
    }
    let text = toml::to_string(&value).map_err(|e| invalid(e.to_string()))?;
    Scenario::parse(&src.path, &text, src.base_dir()).map_err(|e| {
        invalid(match e {
            InputError::Invalid { field, problem, expected, .. } => format!("field `{field}`: {problem}; expected {expected}"),
            InputError::Syntax { message, .. } => message,
            other => other.to_string(),
        })
    })
}
