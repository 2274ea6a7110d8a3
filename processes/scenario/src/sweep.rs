//! The parameter sweep (`stack sweep`): the scenario runner over a grid of config keys, each
//! case a copy of the config with the grid's values and the `--set` overrides written in by
//! dotted path and then parsed and validated like a file (so a bad key or an out-of-range value
//! is the config's own one-line error), every (controller, case) run in parallel, and the
//! per-case rows, the per-controller-and-geometry summary, CSV and Markdown.

use crate::{ScenarioReport, TraceSample, parallel, run};
use stack_config::{ConfigError, Controller, WheelchairConfig};
use stack_mpc::MpcError;

/// Why a sweep cannot be planned or run: one line naming the option (`--grid`, `--set`,
/// `--controller`) and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// A `--grid` part without `=`.
    #[error("--grid {part}: expected KEY=LO:HI:N")]
    GridPart {
        /// The part.
        part: String,
    },
    /// A grid bound or value that is not a finite number.
    #[error("--grid {key}: expected a finite number for {what}, found {found:?}")]
    GridNumber {
        /// The key.
        key: String,
        /// `LO`, `HI` or `the value`.
        what: &'static str,
        /// What was there.
        found: String,
    },
    /// A grid count out of 1..=101.
    #[error("--grid {key}: expected N in 1..=101, found {found:?}")]
    GridCount {
        /// The key.
        key: String,
        /// What was there.
        found: String,
    },
    /// A grid axis with LO > HI.
    #[error("--grid {key}: expected LO <= HI, found {lo} > {hi}")]
    GridOrder {
        /// The key.
        key: String,
        /// LO.
        lo: f64,
        /// HI.
        hi: f64,
    },
    /// A grid range that is neither `V` nor `LO:HI:N`.
    #[error("--grid {key}: expected LO:HI:N, found {found:?}")]
    GridRange {
        /// The key.
        key: String,
        /// What was there.
        found: String,
    },
    /// A key given twice in `--grid`.
    #[error("--grid {key}: given twice")]
    GridTwice {
        /// The key.
        key: String,
    },
    /// An empty `--grid`.
    #[error("--grid: expected at least one KEY=LO:HI:N")]
    GridEmpty,
    /// A `--set` without `=`.
    #[error("--set {found}: expected KEY=VALUE")]
    SetFormat {
        /// The value given.
        found: String,
    },
    /// A level of a dotted key that is not in the table.
    #[error("{flag} {key}: no key `{part}` in {} (it has: {})", level(.at), .has.join(", "))]
    NoKey {
        /// `--set` or `--grid`.
        flag: String,
        /// The dotted key.
        key: String,
        /// The missing level.
        part: String,
        /// The dotted path of the table it is missing from (empty: the config).
        at: String,
        /// The keys that table has.
        has: Vec<String>,
    },
    /// A level that vanished between the check and the lookup (not expected to happen).
    #[error("{flag} {key}: no key `{part}`")]
    KeyLost {
        /// `--set` or `--grid`.
        flag: String,
        /// The dotted key.
        key: String,
        /// The level.
        part: String,
    },
    /// An array index that is not a number up to one past the end.
    #[error("{flag} {key}: expected an index 0..={len} into {}, found `{found}`", level(.at))]
    BadIndex {
        /// `--set` or `--grid`.
        flag: String,
        /// The dotted key.
        key: String,
        /// The dotted path of the array.
        at: String,
        /// The array's length.
        len: usize,
        /// What was there.
        found: String,
    },
    /// An index past the end of an array in the middle of a key.
    #[error("{flag} {key}: {} has {len} entries, found index {index}", level(.at))]
    PastEnd {
        /// `--set` or `--grid`.
        flag: String,
        /// The dotted key.
        key: String,
        /// The dotted path of the array.
        at: String,
        /// The array's length.
        len: usize,
        /// The index.
        index: usize,
    },
    /// A key that goes on below a value.
    #[error("{flag} {key}: {} is a value, not a table", level(.at))]
    NotTable {
        /// `--set` or `--grid`.
        flag: String,
        /// The dotted key.
        key: String,
        /// The dotted path of the value.
        at: String,
    },
    /// An empty key.
    #[error("{flag}: expected a key, found an empty one")]
    EmptyKey {
        /// `--set` or `--grid`.
        flag: String,
    },
    /// A case's document cannot be written as TOML.
    #[error("{file}: cannot write the case: {source}")]
    WriteCase {
        /// The config file.
        file: String,
        /// The serialiser's error.
        #[source]
        source: toml::ser::Error,
    },
    /// A case's config does not parse or validate (the config's own one-line error).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The config cannot be represented as a TOML document.
    #[error("{file}: cannot represent the config: {source}")]
    Represent {
        /// The config file.
        file: String,
        /// The serialiser's error.
        #[source]
        source: toml::ser::Error,
    },
    /// A grid key that holds something other than a number.
    #[error("--grid {key}: expected a numeric config key, found a {found}")]
    NotNumeric {
        /// The key.
        key: String,
        /// The TOML type there.
        found: &'static str,
    },
    /// A grid key the config does not have.
    #[error("--grid {key}: no such key in the config")]
    NoSuchKey {
        /// The key.
        key: String,
    },
    /// More cases than a sweep runs.
    #[error("--grid: expected at most 100000 cases, found {total}")]
    TooMany {
        /// The grid's number of cases.
        total: usize,
    },
    /// No `--controller`.
    #[error("--controller: expected at least one controller")]
    NoController,
    /// A robust controller on a config without `[mpc.minimax]`.
    #[error(
        "--controller {controller:?}: the config has no [mpc.minimax] table (the robust controllers need it)"
    )]
    NoMinimax {
        /// The controller.
        controller: Controller,
    },
    /// A run of the sweep failed.
    #[error("{controller:?} at {values:?}: {source}")]
    Run {
        /// The controller.
        controller: Controller,
        /// The case's grid values.
        values: Vec<f64>,
        /// The runner's error.
        #[source]
        source: MpcError,
    },
}

/// How an error names the table at dotted path `at`.
fn level(at: &str) -> String {
    if at.is_empty() {
        "the config".to_string()
    } else {
        format!("`{at}`")
    }
}

/// The short names of the seed's uncertain parameters: the true plant's half-track and friction.
pub const ALIASES: [(&str, &str); 2] = [
    ("l", "plant.true_half_track_m"),
    ("c", "plant.true_friction"),
];

/// The keys of the (l, c) box; every other grid axis is part of the "geometry" of a summary row.
pub const BOX_KEYS: [&str; 2] = ["plant.true_half_track_m", "plant.true_friction"];

/// The dotted path of `key`: an alias expanded, `a[0]` written `a.0`.
pub fn canonical(key: &str) -> String {
    let key = key.trim();
    let key = ALIASES
        .iter()
        .find(|(a, _)| *a == key)
        .map_or(key, |(_, k)| k);
    key.replace('[', ".").replace(']', "")
}

/// One axis of the grid: `n` values from `lo` to `hi`, ends included.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted config key.
    pub key: String,
    /// First value.
    pub lo: f64,
    /// Last value.
    pub hi: f64,
    /// Number of values (1 = just `lo`).
    pub n: usize,
}

impl Axis {
    /// The values.
    pub fn values(&self) -> Vec<f64> {
        if self.n == 1 {
            return vec![self.lo];
        }
        (0..self.n)
            .map(|i| self.lo + (self.hi - self.lo) * i as f64 / (self.n - 1) as f64)
            // 12 significant digits: the grid's 0.95, not 0.9500000000000001.
            .map(|v: f64| format!("{v:.12e}").parse().unwrap_or(v))
            .collect()
    }
}

/// Parses `--grid KEY=LO:HI:N[,KEY=LO:HI:N...]` (or `KEY=V` for one value); errors name the key.
pub fn parse_grid(spec: &str) -> Result<Vec<Axis>, SweepError> {
    let mut axes: Vec<Axis> = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (key, range) = part.split_once('=').ok_or_else(|| SweepError::GridPart {
            part: part.to_string(),
        })?;
        let key = canonical(key);
        let num = |s: &str, what: &'static str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| SweepError::GridNumber {
                    key: key.clone(),
                    what,
                    found: s.to_string(),
                })
        };
        let f: Vec<&str> = range.split(':').collect();
        let axis = match f.as_slice() {
            [v] => {
                let v = num(v, "the value")?;
                Axis {
                    key: key.clone(),
                    lo: v,
                    hi: v,
                    n: 1,
                }
            }
            [lo, hi, n] => {
                let (lo, hi) = (num(lo, "LO")?, num(hi, "HI")?);
                let n = n
                    .trim()
                    .parse::<usize>()
                    .ok()
                    .filter(|n| (1..=101).contains(n))
                    .ok_or_else(|| SweepError::GridCount {
                        key: key.clone(),
                        found: n.to_string(),
                    })?;
                if hi < lo {
                    return Err(SweepError::GridOrder { key, lo, hi });
                }
                Axis {
                    key: key.clone(),
                    lo,
                    hi,
                    n,
                }
            }
            _ => {
                return Err(SweepError::GridRange {
                    key,
                    found: range.to_string(),
                });
            }
        };
        if axes.iter().any(|a| a.key == axis.key) {
            return Err(SweepError::GridTwice { key });
        }
        axes.push(axis);
    }
    if axes.is_empty() {
        return Err(SweepError::GridEmpty);
    }
    Ok(axes)
}

/// Parses `--set KEY=VALUE`: VALUE as a TOML value (number, boolean, array, inline table,
/// quoted string), else as a bare string (`controller=nominal`).
pub fn parse_set(s: &str) -> Result<(String, toml::Value), SweepError> {
    let (key, value) = s.split_once('=').ok_or_else(|| SweepError::SetFormat {
        found: s.to_string(),
    })?;
    let key = canonical(key);
    let value = value.trim();
    let v = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    Ok((key, v))
}

/// What is at `key` in `doc` (for the numeric check of a grid axis).
fn get<'a>(doc: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(doc, |v, part| match v {
        toml::Value::Table(t) => t.get(part),
        toml::Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    })
}

/// Writes `value` at `key` in `doc`; an array index one past the end appends. Errors name the
/// key and list what exists at the level that failed.
fn set(doc: &mut toml::Value, key: &str, value: toml::Value, flag: &str) -> Result<(), SweepError> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = doc;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let at = parts[..i].join(".");
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    // A key the schema has but this file leaves out (an Option) may be set; the
                    // parse that follows rejects unknown ones with the schema's own message.
                    t.insert(part.to_string(), value);
                    return Ok(());
                }
                if !t.contains_key(*part) {
                    return Err(SweepError::NoKey {
                        flag: flag.to_string(),
                        key: key.to_string(),
                        part: part.to_string(),
                        at,
                        has: t.keys().cloned().collect(),
                    });
                }
                t.get_mut(*part).ok_or_else(|| SweepError::KeyLost {
                    flag: flag.to_string(),
                    key: key.to_string(),
                    part: part.to_string(),
                })?
            }
            toml::Value::Array(a) => {
                let len = a.len();
                let idx = part
                    .parse::<usize>()
                    .ok()
                    .filter(|&k| k <= len)
                    .ok_or_else(|| SweepError::BadIndex {
                        flag: flag.to_string(),
                        key: key.to_string(),
                        at: at.clone(),
                        len,
                        found: part.to_string(),
                    })?;
                if last {
                    if idx == len {
                        a.push(value);
                    } else {
                        a[idx] = value;
                    }
                    return Ok(());
                }
                a.get_mut(idx).ok_or_else(|| SweepError::PastEnd {
                    flag: flag.to_string(),
                    key: key.to_string(),
                    at,
                    len,
                    index: idx,
                })?
            }
            _ => {
                return Err(SweepError::NotTable {
                    flag: flag.to_string(),
                    key: key.to_string(),
                    at,
                });
            }
        };
    }
    Err(SweepError::EmptyKey {
        flag: flag.to_string(),
    })
}

/// The config with `changes` written in, parsed and validated as if it were the file `file`.
pub fn apply(
    base: &toml::Value,
    changes: &[(String, toml::Value, &str)],
    file: &str,
) -> Result<WheelchairConfig, SweepError> {
    let mut doc = base.clone();
    let mut keys = Vec::new();
    for (k, v, flag) in changes {
        set(&mut doc, k, v.clone(), flag)?;
        keys.push(format!("{flag} {k}"));
    }
    let text = toml::to_string(&doc).map_err(|source| SweepError::WriteCase {
        file: file.to_string(),
        source,
    })?;
    let name = if keys.is_empty() {
        file.to_string()
    } else {
        format!("{file} with {}", keys.join(", "))
    };
    Ok(stack_config::parse(&text, &name)?)
}

/// A config as a TOML document (what [`apply`] edits).
pub fn document(cfg: &WheelchairConfig, file: &str) -> Result<toml::Value, SweepError> {
    toml::Value::try_from(cfg).map_err(|source| SweepError::Represent {
        file: file.to_string(),
        source,
    })
}

/// A sweep, checked: every case's config built and validated before anything runs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The grid's axes.
    pub axes: Vec<Axis>,
    /// Controllers, each over every case.
    pub controllers: Vec<Controller>,
    /// The cases: grid values (in the axes' order) and the config.
    pub cases: Vec<(Vec<f64>, WheelchairConfig)>,
}

impl Plan {
    /// Builds every case of `axes` x `sets` on `cfg` (errors name the key; every grid key must
    /// hold a number in the config).
    pub fn new(
        cfg: &WheelchairConfig,
        file: &str,
        axes: Vec<Axis>,
        sets: &[(String, toml::Value)],
        controllers: Vec<Controller>,
    ) -> Result<Self, SweepError> {
        let base = document(cfg, file)?;
        let fixed: Vec<(String, toml::Value, &str)> = sets
            .iter()
            .map(|(k, v)| (k.clone(), v.clone(), "--set"))
            .collect();
        // The --set overrides first, so a grid key may point into something --set added.
        let mut with_sets = base.clone();
        for (k, v, f) in &fixed {
            set(&mut with_sets, k, v.clone(), f)?;
        }
        for a in &axes {
            match get(&with_sets, &a.key) {
                Some(toml::Value::Float(_) | toml::Value::Integer(_)) => {}
                Some(other) => {
                    return Err(SweepError::NotNumeric {
                        key: a.key.clone(),
                        found: other.type_str(),
                    });
                }
                None => {
                    // Let the setter name the level that is missing.
                    set(
                        &mut with_sets.clone(),
                        &a.key,
                        toml::Value::Float(0.0),
                        "--grid",
                    )?;
                    return Err(SweepError::NoSuchKey { key: a.key.clone() });
                }
            }
        }
        let total: usize = axes.iter().map(|a| a.n).product();
        if total > 100_000 {
            return Err(SweepError::TooMany { total });
        }
        let mut cases = Vec::with_capacity(total);
        for k in 0..total {
            let mut rest = k;
            let mut values = vec![0.0; axes.len()];
            for (i, a) in axes.iter().enumerate().rev() {
                values[i] = a.values()[rest % a.n];
                rest /= a.n;
            }
            let mut changes = fixed.clone();
            for (a, v) in axes.iter().zip(&values) {
                // An integer key stays an integer when the value is whole.
                let int = matches!(get(&with_sets, &a.key), Some(toml::Value::Integer(_)));
                let val = if int && v.fract() == 0.0 {
                    toml::Value::Integer(*v as i64)
                } else {
                    toml::Value::Float(*v)
                };
                changes.push((a.key.clone(), val, "--grid"));
            }
            cases.push((values, apply(&base, &changes, file)?));
        }
        if controllers.is_empty() {
            return Err(SweepError::NoController);
        }
        for &controller in &controllers {
            if controller != Controller::Nominal && cfg.mpc.minimax.is_none() {
                return Err(SweepError::NoMinimax { controller });
            }
        }
        Ok(Self {
            axes,
            controllers,
            cases,
        })
    }

    /// Runs every (controller, case) for `duration_s` on `workers` threads; `done` is called
    /// after each run (for a progress bar). Results in (controller, case) order.
    pub fn run(
        &self,
        duration_s: f64,
        workers: usize,
        done: &(dyn Fn() + Sync),
    ) -> Result<Vec<Case>, SweepError> {
        let jobs: Vec<(Controller, usize)> = self
            .controllers
            .iter()
            .flat_map(|&c| (0..self.cases.len()).map(move |k| (c, k)))
            .collect();
        parallel::map(&jobs, workers, |&(controller, k)| {
            let (values, cfg) = &self.cases[k];
            let mut cfg = cfg.clone();
            cfg.mpc.controller = controller;
            let r = run(&cfg, duration_s, true);
            done();
            r.map(|mut report| {
                report.output = Vec::new();
                let trace = std::mem::take(&mut report.trace);
                Case {
                    controller,
                    values: values.clone(),
                    obstacles: cfg
                        .world
                        .obstacles
                        .iter()
                        .map(|o| (o.x_m, o.y_m, o.radius_m))
                        .collect(),
                    chair_radius_m: cfg.plant.chair_radius_m,
                    report,
                    trace,
                }
            })
            .map_err(|source| SweepError::Run {
                controller,
                values: values.clone(),
                source,
            })
        })
        .into_iter()
        .collect()
    }
}

/// One run of the sweep.
#[derive(Debug, Clone)]
pub struct Case {
    /// Controller.
    pub controller: Controller,
    /// Grid values, in the axes' order.
    pub values: Vec<f64>,
    /// The world's obstacles (x, y, radius) of this case.
    pub obstacles: Vec<(f64, f64, f64)>,
    /// The chair's radius, m.
    pub chair_radius_m: f64,
    /// The runner's report.
    pub report: ScenarioReport,
    /// The trajectory, one sample per MPC period.
    pub trace: Vec<TraceSample>,
}

impl Case {
    /// Smallest clearance of the case (infinite when no obstacle became visible).
    pub fn clearance(&self) -> f64 {
        self.report.min_clearance_m.unwrap_or(f64::INFINITY)
    }

    /// The C.G. position of the trace where the chair came closest to an obstacle's surface.
    pub fn closest_point(&self) -> Option<(f64, f64)> {
        self.trace
            .iter()
            .map(|s| (s.state[2], s.state[3]))
            .min_by(|a, b| self.gap(*a).total_cmp(&self.gap(*b)))
    }

    fn gap(&self, (x, y): (f64, f64)) -> f64 {
        self.obstacles
            .iter()
            .map(|&(ox, oy, r)| (x - ox).hypot(y - oy) - r - self.chair_radius_m)
            .fold(f64::INFINITY, f64::min)
    }
}

fn short(key: &str) -> String {
    ALIASES
        .iter()
        .find(|(_, k)| *k == key)
        .map_or(key.to_string(), |(a, _)| a.to_string())
}

fn fmt_clearance(c: f64) -> String {
    if c.is_finite() {
        format!("{c:.3}")
    } else {
        "-".into()
    }
}

/// Every case as CSV: controller, the axes, collisions, min clearance, tracking error, guard
/// stops, evasions, max |u|, failed solves.
pub fn csv(axes: &[Axis], cases: &[Case]) -> String {
    let mut s = String::from("controller");
    for a in axes {
        s += &format!(",{}", a.key);
    }
    s += ",collisions,min_clearance_m,tracking_cost,guard_stops,evasions,max_abs_input_nm,solve_failures\n";
    for c in cases {
        s += &format!("{:?}", c.controller);
        for v in &c.values {
            s += &format!(",{v}");
        }
        let r = &c.report;
        s += &format!(
            ",{},{},{:.6},{},{},{:.4},{}\n",
            r.collisions,
            r.min_clearance_m
                .map_or(String::new(), |m| format!("{m:.6}")),
            r.tracking_cost_integral,
            r.guard_stops,
            r.evasions,
            r.max_abs_input_nm,
            r.solve_failures
        );
    }
    s
}

/// Every case as a Markdown table.
pub fn cases_table(axes: &[Axis], cases: &[Case]) -> String {
    let mut s = String::from("| controller |");
    for a in axes {
        s += &format!(" {} |", short(&a.key));
    }
    s += " collisions | min clearance (m) | tracking error J | guard stops |\n|---|";
    s += &"---|".repeat(axes.len() + 4);
    s += "\n";
    for c in cases {
        s += &format!("| {:?} |", c.controller);
        for v in &c.values {
            s += &format!(" {v:.4} |");
        }
        let r = &c.report;
        s += &format!(
            " {} | {} | {:.2} | {} |\n",
            r.collisions,
            fmt_clearance(c.clearance()),
            r.tracking_cost_integral,
            r.guard_stops
        );
    }
    s
}

/// One summary row: a controller at one value of the non-box axes ("geometry"), over the box.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Controller.
    pub controller: Controller,
    /// (key, value) of every axis that is not l or c.
    pub geometry: Vec<(String, f64)>,
    /// Cases in the group.
    pub cases: usize,
    /// Cases with at least one collision.
    pub colliding: usize,
    /// Smallest clearance, m.
    pub min_clearance_m: f64,
    /// Worst tracking error J.
    pub worst_tracking: f64,
    /// Cases with a guard stop.
    pub guarded: usize,
}

/// The cases grouped by controller and geometry (every axis but l and c), in first-seen order.
pub fn summarise(axes: &[Axis], cases: &[Case]) -> Vec<Summary> {
    let mut out: Vec<Summary> = Vec::new();
    for c in cases {
        let geometry: Vec<(String, f64)> = axes
            .iter()
            .zip(&c.values)
            .filter(|(a, _)| !BOX_KEYS.contains(&a.key.as_str()))
            .map(|(a, v)| (a.key.clone(), *v))
            .collect();
        let i = match out
            .iter()
            .position(|s| s.controller == c.controller && s.geometry == geometry)
        {
            Some(i) => i,
            None => {
                out.push(Summary {
                    controller: c.controller,
                    geometry,
                    cases: 0,
                    colliding: 0,
                    min_clearance_m: f64::INFINITY,
                    worst_tracking: 0.0,
                    guarded: 0,
                });
                out.len() - 1
            }
        };
        let s = &mut out[i];
        s.cases += 1;
        s.colliding += usize::from(c.report.collisions > 0);
        s.min_clearance_m = s.min_clearance_m.min(c.clearance());
        s.worst_tracking = s.worst_tracking.max(c.report.tracking_cost_integral);
        s.guarded += usize::from(c.report.guard_stops > 0);
    }
    out
}

/// The summary as a Markdown table.
pub fn summary_table(rows: &[Summary]) -> String {
    let geo: Vec<String> = rows
        .first()
        .map(|r| r.geometry.iter().map(|(k, _)| short(k)).collect())
        .unwrap_or_default();
    let mut s = String::from("| controller |");
    for g in &geo {
        s += &format!(" {g} |");
    }
    s += " cases | cases with a collision | min clearance (m) | worst J | cases with a guard stop |\n|---|";
    s += &"---|".repeat(geo.len() + 5);
    s += "\n";
    for r in rows {
        s += &format!("| {:?} |", r.controller);
        for (_, v) in &r.geometry {
            s += &format!(" {v:.3} |");
        }
        s += &format!(
            " {} | {} | {} | {:.2} | {} |\n",
            r.cases,
            r.colliding,
            fmt_clearance(r.min_clearance_m),
            r.worst_tracking,
            r.guarded
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_spec_parses_and_rejects_with_the_key() {
        let a = parse_grid("l=0.08:0.12:5, c=0.03:0.07:3,world.obstacles[0].y_m=0.2").unwrap();
        assert_eq!(a[0].key, "plant.true_half_track_m");
        assert_eq!(a[0].values().len(), 5);
        assert!((a[0].values()[4] - 0.12).abs() < 1e-15);
        assert_eq!(a[1].key, "plant.true_friction");
        assert_eq!(a[2].key, "world.obstacles.0.y_m");
        assert_eq!(a[2].values(), vec![0.2]);
        for (bad, needle) in [
            (
                "l=0.12:0.08:5",
                "--grid plant.true_half_track_m: expected LO <= HI",
            ),
            (
                "c=0.03:0.07:0",
                "--grid plant.true_friction: expected N in 1..=101",
            ),
            (
                "c=0.03:x:2",
                "--grid plant.true_friction: expected a finite number for HI",
            ),
            ("l", "--grid l: expected KEY=LO:HI:N"),
            ("l=1:2", "--grid plant.true_half_track_m: expected LO:HI:N"),
            ("l=1:2:2,l=1:2:2", "given twice"),
        ] {
            let e = parse_grid(bad).unwrap_err().to_string();
            assert!(e.contains(needle), "{bad}: {e}");
            assert!(!e.contains('\n'));
        }
    }

    fn plan(grid: &str, sets: &[&str]) -> Result<Plan, SweepError> {
        let cfg = stack_config::default_wheelchair();
        let sets: Vec<_> = sets.iter().map(|s| parse_set(s).unwrap()).collect();
        Plan::new(
            &cfg,
            "wheelchair.toml",
            parse_grid(grid)?,
            &sets,
            vec![Controller::Nominal],
        )
    }

    /// Every case carries its grid values and the overrides; bad keys and out-of-range values
    /// are one-line errors naming the key.
    #[test]
    fn cases_carry_the_values_and_bad_keys_are_named() {
        let p = plan(
            "l=0.08:0.12:2,world.obstacles.0.radius_m=0.3:0.5:3",
            &["guard.enabled=false", "mpc.horizon=8"],
        )
        .unwrap();
        assert_eq!(p.cases.len(), 6);
        let (v, c) = &p.cases[5];
        assert_eq!(v, &vec![0.12, 0.5]);
        assert_eq!(c.plant.true_half_track_m, 0.12);
        assert_eq!(c.world.obstacles[0].radius_m, 0.5);
        assert!(!c.guard.enabled);
        assert_eq!(c.mpc.horizon, 8);
        // The rest of the config is the file's.
        let base = stack_config::default_wheelchair();
        assert_eq!(c.mpc.q, base.mpc.q);
        assert_eq!(c.bmi.script, base.bmi.script);
        // A second obstacle appended by --set, then swept.
        let p = plan(
            "world.obstacles.1.y_m=-1:1:2",
            &["world.obstacles.1={x_m = 11.0, y_m = 0.0, radius_m = 0.3}"],
        )
        .unwrap();
        assert_eq!(p.cases[1].1.world.obstacles.len(), 2);
        assert_eq!(p.cases[1].1.world.obstacles[1].y_m, 1.0);
        for (grid, sets, needle) in [
            (
                "plant.true_frictoin=0:1:2",
                &[][..],
                "--grid plant.true_frictoin: no such key",
            ),
            ("plnt.x=0:1:2", &[], "no key `plnt` in the config"),
            ("c=-1:0.05:2", &[], "key `plant.true_friction`: expected"),
            (
                "graph.name=1:2:2",
                &[],
                "--grid graph.name: expected a numeric config key, found a string",
            ),
            (
                "world.obstacles.3.y_m=0:1:2",
                &[],
                "expected an index 0..=1",
            ),
            ("l=0.1:0.12:2", &["mpc.controler=nominal"], "mpc.controler"),
            (
                "l=0.1:0.12:2",
                &["mpc.horizon=0"],
                "key `mpc.horizon`: expected",
            ),
        ] {
            let e = plan(grid, sets).unwrap_err().to_string();
            assert!(e.contains(needle), "{grid} {sets:?}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }

    /// The default file round-trips through the TOML document unchanged (so a case differs
    /// from the file only where the sweep wrote).
    #[test]
    fn the_document_round_trips() {
        let cfg = stack_config::default_wheelchair();
        let same = apply(&document(&cfg, "f").unwrap(), &[], "f").unwrap();
        assert_eq!(same, cfg);
    }

    /// A 2 x 2 sweep of both controllers: the runs are the runner's own (same report as a
    /// direct run), and the summary counts them per controller.
    #[test]
    fn a_two_by_two_sweep_runs_both_controllers() {
        let cfg = stack_config::default_wheelchair();
        let p = Plan::new(
            &cfg,
            "f",
            parse_grid("l=0.08:0.12:2,c=0.03:0.07:2").unwrap(),
            &[],
            vec![Controller::Nominal, Controller::MinimaxRt],
        )
        .unwrap();
        let n = std::sync::atomic::AtomicUsize::new(0);
        let cases = p
            .run(6.0, 2, &|| {
                n.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            })
            .unwrap();
        assert_eq!(cases.len(), 8);
        assert_eq!(n.into_inner(), 8);
        let mut direct = cfg.clone();
        direct.mpc.controller = Controller::MinimaxRt;
        direct.plant.true_half_track_m = 0.12;
        direct.plant.true_friction = 0.03;
        let mut want = run(&direct, 6.0, false).unwrap();
        want.output = Vec::new();
        let got = &cases[4 + 2];
        assert_eq!(
            (got.controller, got.values.clone()),
            (Controller::MinimaxRt, vec![0.12, 0.03])
        );
        assert_eq!(got.report, want);
        assert!(!got.trace.is_empty());
        let s = summarise(&p.axes, &cases);
        assert_eq!(s.len(), 2);
        assert!(s.iter().all(|r| r.cases == 4 && r.geometry.is_empty()));
        let csv = csv(&p.axes, &cases);
        assert_eq!(csv.lines().count(), 9);
        assert!(
            csv.starts_with("controller,plant.true_half_track_m,plant.true_friction,collisions")
        );
        assert!(summary_table(&s).contains("| Nominal | 4 |"));
    }
}
