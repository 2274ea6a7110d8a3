use super::*;
use serde_json::json;

const EPOCH: u64 = 1_000_000_000_000;

/// A small recording in the recorder's format, written here with the `mcap` crate's writer:
/// 2 s of a wheelchair run at 100 Hz state and actuator, 10 Hz plans (one late), BMI decisions,
/// a guard event, a manoeuvre, and a NaN torque.
fn recording(chunk: u64) -> Vec<u8> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let opts = mcap::WriteOptions::new()
            .chunk_size(Some(chunk))
            .compression(None);
        let mut w = opts.create(&mut buf).unwrap();
        let mut meta = BTreeMap::new();
        meta.insert("epoch_ns".to_string(), EPOCH.to_string());
        meta.insert(
            "config".to_string(),
            stack_config::DEFAULT_WHEELCHAIR.to_string(),
        );
        w.write_metadata(&mcap::records::Metadata {
            name: "stack.run".into(),
            metadata: meta,
        })
        .unwrap();
        let none = BTreeMap::new();
        let mut ch = BTreeMap::new();
        for t in [
            "/plant/state",
            "/plant/actuator",
            "/mpc/plan",
            "/bmi/command",
            "/guard/event",
            "/mpc/manoeuvre",
        ] {
            let s = w
                .add_schema(&format!("stack.{t}"), "jsonschema", br#"{"type":"object"}"#)
                .unwrap();
            ch.insert(t, w.add_channel(s, t, "json", &none).unwrap());
        }
        let mut seq = 0;
        let mut put = |w: &mut mcap::Writer<_>, topic: &str, t: f64, v: Value| {
            seq += 1;
            let stamp = EPOCH + (t * 1e9) as u64;
            let h = mcap::records::MessageHeader {
                channel_id: ch[topic],
                sequence: seq,
                log_time: stamp + 1000,
                publish_time: stamp,
            };
            w.write_to_known_channel(&h, &serde_json::to_vec(&v).unwrap())
                .unwrap();
        };
        for k in 0..200 {
            let t = k as f64 * 0.01;
            let x = t;
            let y = if t > 1.0 { 0.3 * (t - 1.0) } else { 0.0 };
            put(
                &mut w,
                "/plant/state",
                t,
                json!({"header": {"seq": k, "stamp_ns": 0}, "dim": 5, "x": [1.0, 0.1, x, y, 0.0, 0,0,0,0,0,0,0,0,0,0,0]}),
            );
            let u0: Value = if k == 50 {
                json!("NaN")
            } else {
                json!(2.0 + t)
            };
            put(
                &mut w,
                "/plant/actuator",
                t,
                json!({"header": {"seq": k}, "mode": if k > 150 { 3 } else { 0 }, "order": k % 3, "u": [u0, 1.0]}),
            );
            if k % 10 == 0 {
                let solve = if k == 100 { 150_000_000 } else { 2_000_000 };
                put(
                    &mut w,
                    "/mpc/plan",
                    t,
                    json!({"header": {"seq": k / 10}, "period_ns": 100_000_000, "solve_time_ns": solve, "reference": [1.0, 0.0]}),
                );
                let class = if k == 100 { 1 } else { 0 };
                put(
                    &mut w,
                    "/bmi/command",
                    t,
                    json!({"header": {"seq": k / 10}, "class": class, "value": 0.7, "probabilities": [0.2, 0.7, 0.1]}),
                );
                put(
                    &mut w,
                    "/mpc/manoeuvre",
                    t,
                    json!({"header": {"seq": k / 10}, "active": 1, "side": 1, "evasions_started": 1, "s_start_m": 3.0, "half_length_m": 3.0, "radius_m": 1.5, "prior_start_m": 0.0, "prior_radius_m": 0.0}),
                );
            }
        }
        put(
            &mut w,
            "/guard/event",
            1.5,
            json!({"header": {"seq": 0}, "reason": 1}),
        );
        w.finish().unwrap();
    }
    buf.into_inner()
}

fn texts(svg: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg).expect("well-formed SVG");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect()
}

/// Every figure of a small recording is valid SVG carrying its series and a PNG of the
/// figure's size; the times are scenario times; the reference path follows the manoeuvre.
#[test]
fn a_small_recording_plots_every_figure() {
    let rec = Recording::parse(&recording(4096), "t.mcap", None).unwrap();
    assert!(rec.truncated.is_none());
    assert!(matches!(rec.config, Some(AnyConfig::Wheelchair(_))));
    assert_eq!(rec.count("/plant/state"), 200);
    assert_eq!(rec.topics["/plant/state"][0].0, 0.0);
    assert!(
        rec.series("/plant/actuator", "u.0")[50].1.is_nan(),
        "NaN kept as NaN"
    );
    let dir = std::env::temp_dir().join(format!("stack-plot-run-{}", std::process::id()));
    let figs = rec.figures();
    let stems: Vec<&str> = figs.iter().map(|f| f.0).collect();
    assert_eq!(stems, ["trajectory", "inputs", "bmi", "solver"]);
    let want: [(&str, &[&str]); 4] = [
        (
            "trajectory",
            &["C.G.", "obstacle", "reference path", "guard stop (1)"],
        ),
        (
            "inputs",
            &[
                "v",
                "v reference",
                "ω",
                "u_r",
                "u_l",
                "order m",
                "mode (0 normal, 1 plan tail, 2 safe stop, 3 guard)",
            ],
        ),
        (
            "bmi",
            &[
                "p(rest)",
                "p(left)",
                "p(right)",
                "evasion command (+1 left, -1 right): 1",
            ],
        ),
        (
            "solver",
            &[
                "solver: 20 plans, 1 past the period",
                "solve time",
                "deadline miss",
            ],
        ),
    ];
    for ((stem, fig), (s2, labels)) in figs.iter().zip(want) {
        assert_eq!(*stem, s2);
        let [svg, png] = fig.save(&dir, stem).unwrap();
        let t = texts(&std::fs::read_to_string(&svg).unwrap());
        for l in labels {
            assert!(t.iter().any(|x| x == l), "{stem}: {l} missing from {t:?}");
        }
        let dec = png::Decoder::new(std::fs::File::open(&png).unwrap());
        let info = dec.read_info().unwrap().info().clone();
        assert_eq!((info.width, info.height), fig.size(), "{stem}");
    }
    // The guard stop is drawn where the chair was at 1.5 s.
    assert_eq!(rec.position_at(1.5), Some((1.5, 0.3 * 0.5)));
    // The reference path: straight, then the manoeuvre's half-oval of radius 1.5 m from s = 3 m.
    let cfg = stack_config::default_wheelchair();
    let path = reference_path(&cfg, rec.last_manoeuvre(), 9.0);
    let peak = path.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    assert!((peak - 1.5).abs() < 1e-3, "{peak}");
    assert!(path.iter().filter(|p| p.0 < 3.0).all(|p| p.1 == 0.0));
    if std::env::var_os("STACK_PLOT_KEEP").is_none() {
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// A recording cut short (a killed recorder: no summary, the last chunk unfinished) is read up
/// to its last whole chunk and says so; a file that is not MCAP is a one-line error.
#[test]
fn a_cut_recording_reads_up_to_its_last_chunk() {
    let whole = recording(2048);
    let cut = &whole[..whole.len() * 2 / 3];
    let rec = Recording::parse(cut, "cut.mcap", None).unwrap();
    let n = rec.count("/plant/state");
    assert!(rec.truncated.is_some());
    assert!(n > 50 && n < 200, "{n}");
    let e = Recording::parse(b"not an mcap file at all", "x.mcap", None)
        .err()
        .unwrap();
    assert!(e.starts_with("x.mcap: ") && !e.contains('\n'), "{e}");
}

/// An arm recording (state of dimension 12, no config) gives the arm's figure.
#[test]
fn an_arm_recording_gives_the_arm_figure() {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut buf).unwrap();
        let none = BTreeMap::new();
        let c = w.add_channel(0, "/plant/state", "json", &none).unwrap();
        for k in 0..10u32 {
            let h = mcap::records::MessageHeader {
                channel_id: c,
                sequence: k,
                log_time: k as u64,
                publish_time: k as u64 * 1_000_000,
            };
            let v = json!({"dim": 12, "x": [0.01 * k as f64, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]});
            w.write_to_known_channel(&h, &serde_json::to_vec(&v).unwrap())
                .unwrap();
        }
        w.finish().unwrap();
    }
    let rec = Recording::parse(&buf.into_inner(), "arm.mcap", None).unwrap();
    let figs = rec.figures();
    assert_eq!(figs.len(), 1);
    assert_eq!(figs[0].0, "arm");
    let t = texts(&figs[0].1.to_svg().unwrap());
    assert!(t.iter().any(|x| x == "q_m pivot"), "{t:?}");
}
