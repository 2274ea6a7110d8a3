//! `stack plot RUN.mcap --out DIR`: the figures of a recording (the recorder's format,
//! docs/operating/recording.md: one JSON message per sample, channel `/plant/state` etc., NaN as the string
//! "NaN", publish time = the sample's stamp, metadata `stack.run` with `epoch_ns` and `config`).
//! Wheelchair: the C.G. trajectory with the obstacles, the reference path and the guard's stops;
//! v, ω and both torques over time with the DAC's order and mode; the BMI decisions with their
//! probabilities; the solver's time per plan with the deadline misses. Flexible arm: q, the
//! set-point and the torques.

use serde_json::Value;
use stack_config::{AnyConfig, WheelchairConfig};
use stack_plot::{Chart, Colour, Figure, Shape};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The messages of a recording, by channel topic: (scenario time s, message).
pub struct Recording {
    /// Topic -> messages in file order.
    pub topics: BTreeMap<String, Vec<(f64, Value)>>,
    /// The graph config named by the recording's `stack.run` metadata, if it parses.
    pub config: Option<AnyConfig>,
    /// Why the reading stopped early (a recorder killed mid-chunk), if it did.
    pub truncated: Option<String>,
}

/// A float of a message: a JSON number, or "NaN" / "Infinity" / "-Infinity".
pub fn num(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().unwrap_or(f64::NAN),
        Value::String(s) if s == "Infinity" => f64::INFINITY,
        Value::String(s) if s == "-Infinity" => f64::NEG_INFINITY,
        _ => f64::NAN,
    }
}

fn at(v: &Value, path: &str) -> f64 {
    let mut cur = v;
    for part in path.split('.') {
        cur = match part.parse::<usize>() {
            Ok(i) => &cur[i],
            Err(_) => &cur[part],
        };
    }
    num(cur)
}

impl Recording {
    /// Reads an MCAP file's bytes linearly (so a file without a summary section, from a killed
    /// recorder, is read up to its last whole record); `file` names it in errors.
    pub fn parse(bytes: &[u8], file: &str, config: Option<AnyConfig>) -> Result<Self, String> {
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(format!(
                "{file}: not an MCAP file (no MCAP magic at the start)"
            ));
        }
        let reader = mcap::read::LinearReader::new(bytes)
            .map_err(|e| format!("{file}: not an MCAP file: {e}"))?;
        let mut channels: BTreeMap<u16, String> = BTreeMap::new();
        let mut raw: Vec<(u16, u64, Vec<u8>)> = Vec::new();
        let mut epoch: Option<u64> = None;
        let mut config = config;
        let mut truncated = None;
        for rec in reader {
            let rec = match rec {
                Ok(r) => r,
                Err(e) => {
                    truncated = Some(format!(
                        "{file}: read up to a damaged or unfinished record: {e}"
                    ));
                    break;
                }
            };
            match rec {
                mcap::records::Record::Channel(c) => {
                    channels.insert(c.id, c.topic.clone());
                }
                mcap::records::Record::Message { header, data } => {
                    raw.push((header.channel_id, header.publish_time, data.into_owned()));
                }
                mcap::records::Record::Chunk { header, data } => {
                    match mcap::read::ChunkReader::new(header, &data) {
                        Ok(chunk) => {
                            for r in chunk {
                                match r {
                                    Ok(mcap::records::Record::Channel(c)) => {
                                        channels.insert(c.id, c.topic.clone());
                                    }
                                    Ok(mcap::records::Record::Message { header, data }) => raw
                                        .push((
                                            header.channel_id,
                                            header.publish_time,
                                            data.into_owned(),
                                        )),
                                    Ok(_) => {}
                                    Err(e) => {
                                        truncated = Some(format!("{file}: a damaged chunk: {e}"));
                                        break;
                                    }
                                }
                            }
                        }
                        Err(e) => truncated = Some(format!("{file}: a damaged chunk: {e}")),
                    }
                }
                mcap::records::Record::Metadata(m) if m.name == "stack.run" => {
                    epoch = m.metadata.get("epoch_ns").and_then(|s| s.parse().ok());
                    if config.is_none() {
                        config = m.metadata.get("config").and_then(|c| {
                            stack_config::parse_any(c, "stack.run config")
                                .ok()
                                .or_else(|| stack_config::load_any(Path::new(c)).ok())
                        });
                    }
                }
                _ => {}
            }
        }
        let epoch = epoch.or_else(|| raw.iter().map(|m| m.1).min()).unwrap_or(0);
        let mut topics: BTreeMap<String, Vec<(f64, Value)>> = BTreeMap::new();
        for (ch, publish, data) in raw {
            let Some(topic) = channels.get(&ch) else {
                continue;
            };
            let Ok(v) = serde_json::from_slice::<Value>(&data) else {
                continue;
            };
            let t = (publish as f64 - epoch as f64) * 1e-9;
            topics.entry(topic.clone()).or_default().push((t, v));
        }
        Ok(Self {
            topics,
            config,
            truncated,
        })
    }

    fn series(&self, topic: &str, path: &str) -> Vec<(f64, f64)> {
        self.topics
            .get(topic)
            .map(|m| m.iter().map(|(t, v)| (*t, at(v, path))).collect())
            .unwrap_or_default()
    }

    fn count(&self, topic: &str) -> usize {
        self.topics.get(topic).map_or(0, Vec::len)
    }

    /// At most `n` points, evenly strided (a 1 kHz topic over minutes is too much for an SVG).
    fn thin(p: Vec<(f64, f64)>, n: usize) -> Vec<(f64, f64)> {
        let step = p.len().div_ceil(n.max(1)).max(1);
        p.into_iter().step_by(step).collect()
    }

    fn is_arm(&self) -> bool {
        match &self.config {
            Some(AnyConfig::FlexibleArm(_)) => true,
            Some(AnyConfig::Wheelchair(_)) => false,
            None => self
                .topics
                .get("/plant/state")
                .and_then(|m| m.first())
                .is_some_and(|(_, v)| v["dim"].as_u64() != Some(5)),
        }
    }

    /// The C.G. position at time `t` (the state sample at or just before it).
    fn position_at(&self, t: f64) -> Option<(f64, f64)> {
        let m = self.topics.get("/plant/state")?;
        let i = m.partition_point(|(ts, _)| *ts <= t).saturating_sub(1);
        m.get(i).map(|(_, v)| (at(v, "x.2"), at(v, "x.3")))
    }

    /// The figures: (file stem, figure).
    pub fn figures(&self) -> Vec<(&'static str, Figure)> {
        if self.is_arm() {
            return vec![("arm", self.arm())];
        }
        let wc = match &self.config {
            Some(AnyConfig::Wheelchair(c)) => Some(c.as_ref()),
            _ => None,
        };
        vec![
            ("trajectory", self.trajectory(wc)),
            ("inputs", self.inputs()),
            ("bmi", self.bmi()),
            ("solver", self.solver()),
        ]
    }

    fn trajectory(&self, cfg: Option<&WheelchairConfig>) -> Figure {
        let path = Self::thin(
            self.topics
                .get("/plant/state")
                .map(|m| {
                    m.iter()
                        .map(|(_, v)| (at(v, "x.2"), at(v, "x.3")))
                        .collect()
                })
                .unwrap_or_default(),
            4000,
        );
        let mut c = Chart::new("C.G. trajectory", "x (m)", "y (m)");
        c.equal_axes = true;
        if let Some(cfg) = cfg {
            for (i, o) in cfg.world.obstacles.iter().enumerate() {
                c = c.circle(
                    if i == 0 { "obstacle" } else { "" },
                    Colour::GREY,
                    (o.x_m, o.y_m),
                    o.radius_m,
                );
            }
            let x_end = path
                .iter()
                .map(|p| p.0)
                .fold(cfg.plant.initial_pose[0], f64::max);
            c = c.line(
                "reference path",
                Colour::GREEN,
                reference_path(cfg, self.last_manoeuvre(), x_end),
            );
        }
        c = c.line("C.G.", Colour::BLUE, path);
        let stops: Vec<(f64, f64)> = self
            .topics
            .get("/guard/event")
            .into_iter()
            .flatten()
            .filter_map(|(t, _)| self.position_at(*t))
            .collect();
        c = c.markers(
            &format!("guard stop ({})", stops.len()),
            Colour::ORANGE,
            Shape::Triangle,
            stops,
        );
        let hits: Vec<(f64, f64)> = self
            .topics
            .get("/plant/collision")
            .into_iter()
            .flatten()
            .filter_map(|(t, _)| self.position_at(*t))
            .collect();
        if !hits.is_empty() {
            c = c.markers(
                &format!("collision ({})", hits.len()),
                Colour::RED,
                Shape::Cross,
                hits,
            );
        }
        Figure::new("", vec![c], 1)
    }

    fn last_manoeuvre(&self) -> Option<Value> {
        self.topics
            .get("/mpc/manoeuvre")?
            .iter()
            .rev()
            .find(|(_, v)| v["evasions_started"].as_u64().unwrap_or(0) > 0)
            .map(|(_, v)| v.clone())
    }

    fn inputs(&self) -> Figure {
        let n = 3000;
        let v = Chart::new("speed", "t (s)", "v (m/s)")
            .line(
                "v",
                Colour::BLUE,
                Self::thin(self.series("/plant/state", "x.0"), n),
            )
            .line(
                "v reference",
                Colour::GREEN,
                self.series("/mpc/plan", "reference.0"),
            );
        let w = Chart::new("yaw rate", "t (s)", "ω (rad/s)")
            .line(
                "ω",
                Colour::BLUE,
                Self::thin(self.series("/plant/state", "x.1"), n),
            )
            .line(
                "ω reference",
                Colour::GREEN,
                self.series("/mpc/plan", "reference.1"),
            );
        let u = Chart::new("torques", "t (s)", "u (N m)")
            .line(
                "u_r",
                Colour::RED,
                Self::thin(self.series("/plant/actuator", "u.0"), n),
            )
            .line(
                "u_l",
                Colour::BLUE,
                Self::thin(self.series("/plant/actuator", "u.1"), n),
            );
        let m = Chart::new("DAC", "t (s)", "order m / mode")
            .line(
                "order m",
                Colour::PURPLE,
                Self::thin(self.series("/plant/actuator", "order"), n),
            )
            .line(
                "mode (0 normal, 1 plan tail, 2 safe stop, 3 guard)",
                Colour::ORANGE,
                Self::thin(self.series("/plant/actuator", "mode"), n),
            );
        Figure::new("", vec![v, w, u, m], 2)
    }

    fn bmi(&self) -> Figure {
        let mut p = Chart::new("BMI decisions", "t (s)", "class / probability");
        p = p
            .line(
                "p(rest)",
                Colour::GREY,
                self.series("/bmi/command", "probabilities.0"),
            )
            .line(
                "p(left)",
                Colour::BLUE,
                self.series("/bmi/command", "probabilities.1"),
            )
            .line(
                "p(right)",
                Colour::RED,
                self.series("/bmi/command", "probabilities.2"),
            );
        let decisions: Vec<(f64, f64)> = self
            .series("/bmi/command", "class")
            .into_iter()
            .filter(|(_, c)| *c != 0.0)
            .collect();
        p = p.markers(
            &format!("evasion command (+1 left, -1 right): {}", decisions.len()),
            Colour::BLACK,
            Shape::Dot,
            decisions,
        );
        p.y_range = Some((-1.2, 1.2));
        Figure::new("", vec![p], 1)
    }

    fn solver(&self) -> Figure {
        let plans = self.topics.get("/mpc/plan").cloned().unwrap_or_default();
        let time: Vec<(f64, f64)> = plans
            .iter()
            .map(|(t, v)| (*t, at(v, "solve_time_ns") * 1e-6))
            .collect();
        let late: Vec<(f64, f64)> = plans
            .iter()
            .filter(|(_, v)| at(v, "solve_time_ns") > at(v, "period_ns"))
            .map(|(t, v)| (*t, at(v, "solve_time_ns") * 1e-6))
            .collect();
        let period: Vec<(f64, f64)> = plans
            .iter()
            .map(|(t, v)| (*t, at(v, "period_ns") * 1e-6))
            .collect();
        let c = Chart::new(
            &format!(
                "solver: {} plans, {} past the period",
                plans.len(),
                late.len()
            ),
            "t (s)",
            "solve time (ms)",
        )
        .line("solve time", Colour::BLUE, time)
        .line("period (deadline)", Colour::GREY, period)
        .markers("deadline miss", Colour::RED, Shape::Cross, late);
        Figure::new("", vec![c], 1)
    }

    fn arm(&self) -> Figure {
        let n = 3000;
        let q = Chart::new("motor angles", "t (s)", "q_m (rad)")
            .line(
                "q_m pivot",
                Colour::BLUE,
                Self::thin(self.series("/plant/state", "x.0"), n),
            )
            .line(
                "q_m C-arc",
                Colour::RED,
                Self::thin(self.series("/plant/state", "x.1"), n),
            )
            .line(
                "set-point pivot",
                Colour::GREEN,
                self.series("/mpc/plan", "reference.0"),
            )
            .line(
                "set-point C-arc",
                Colour::ORANGE,
                self.series("/mpc/plan", "reference.1"),
            );
        let u = Chart::new("torques", "t (s)", "u (N m)")
            .line(
                "u pivot",
                Colour::BLUE,
                Self::thin(self.series("/plant/actuator", "u.0"), n),
            )
            .line(
                "u C-arc",
                Colour::RED,
                Self::thin(self.series("/plant/actuator", "u.1"), n),
            );
        Figure::new("", vec![q, u], 1)
    }
}

/// The reference path in the world: the straight path from the initial pose and the half-oval
/// of the recorded manoeuvre (`stack_mpc::reference`, the mpc's own geometry).
fn reference_path(cfg: &WheelchairConfig, m: Option<Value>, x_end: f64) -> Vec<(f64, f64)> {
    use stack_mpc::reference::{Evasion, ReferenceGenerator};
    let g = ReferenceGenerator::new(cfg.reference, cfg.plant.initial_pose);
    let ev = m.map(|v| Evasion {
        s_start: at(&v, "s_start_m"),
        half_length: at(&v, "half_length_m"),
        radius: at(&v, "radius_m"),
        side: at(&v, "side"),
        prior_start: at(&v, "prior_start_m"),
        prior_radius: at(&v, "prior_radius_m"),
    });
    let len = (x_end - cfg.plant.initial_pose[0]).max(1.0);
    (0..=400)
        .map(|k| {
            let s = len * k as f64 / 400.0;
            let e = ev.map_or(0.0, |e| e.offset(s));
            let p = g.to_world(s, e);
            (p[0], p[1])
        })
        .collect()
}

/// `stack plot`: every figure as SVG and PNG into `out`.
pub fn run(file: &Path, config: Option<PathBuf>, out: &Path) -> Result<i32, String> {
    let name = file.display().to_string();
    let bytes = std::fs::read(file).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let config = match config {
        Some(p) => Some(stack_config::load_any(&p).map_err(|e| e.to_string())?),
        None => None,
    };
    let rec = Recording::parse(&bytes, &name, config)?;
    if rec.topics.is_empty() {
        return Err(format!("{name}: no messages"));
    }
    if let Some(t) = &rec.truncated {
        eprintln!("stack: {t}");
    }
    if rec.config.is_none() {
        eprintln!(
            "stack: {name}: no readable config in the recording (pass --config): no obstacles or reference path drawn"
        );
    }
    let mut written = Vec::new();
    for (stem, fig) in rec.figures() {
        let [svg, png] = fig.save(out, stem).map_err(|e| e.to_string())?;
        written.push(svg.display().to_string());
        written.push(png.display().to_string());
    }
    eprintln!(
        "stack: {name}: {} messages on {} topics ({} state, {} actuator, {} plans); wrote {}",
        rec.topics.values().map(Vec::len).sum::<usize>(),
        rec.topics.len(),
        rec.count("/plant/state"),
        rec.count("/plant/actuator"),
        rec.count("/mpc/plan"),
        written.join(", ")
    );
    Ok(0)
}

#[cfg(test)]
mod tests;
