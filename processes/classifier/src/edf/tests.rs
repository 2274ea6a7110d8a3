use super::*;
use stack_golden::edf::Golden as EdfGolden;
use stack_golden::welch::Golden as WelchGolden;

fn data_dir() -> std::path::PathBuf {
    stack_golden::eeg_dir()
}

/// The 13 electrodes of S001R04 from sample 1600 equal the samples in welch_golden.json (written
/// by an independent reader); the header is as the data README documents it.
#[test]
fn reads_s001r04_like_the_reference() {
    let f = EdfFile::read(&data_dir().join("S001R04.edf")).unwrap();
    let h = &f.header;
    assert_eq!(
        (
            h.signals.len(),
            h.n_records,
            h.record_duration_s,
            h.reserved.as_str()
        ),
        (65, 125, 1.0, "EDF+C")
    );
    let g: WelchGolden = stack_golden::load("welch_scipy.json");
    for (label, want) in g.channel_labels_in_file.iter().zip(&g.samples_uV) {
        let i = f.signal_index(label).unwrap_or_else(|| panic!("{label}"));
        assert_eq!(f.sample_rate(i), Some(160.0));
        let x = f.physical(i).unwrap();
        assert_eq!(x.len(), 125 * 160);
        assert_eq!(
            &x[g.source.start_sample..g.source.start_sample + g.source.n_samples],
            &want[..],
            "{label}"
        );
    }
    // Labels are found with or without the dots, in any case.
    assert_eq!(f.signal_index("c3"), f.signal_index("C3.."));
    assert!(f.signal_index("XX").is_none());
    // Annotations: the run alternates rest (T0) and imagery (T1 / T2), about 4.1-4.2 s each.
    assert!(f.annotations.len() >= 29, "{}", f.annotations.len());
    assert!(
        f.annotations
            .iter()
            .all(|a| ["T0", "T1", "T2"].contains(&a.text.as_str()))
    );
    assert_eq!(f.annotations[0].onset_s, 0.0);
    assert!(
        f.annotations
            .windows(2)
            .all(|w| w[1].onset_s > w[0].onset_s)
    );
}

/// Every truncation of a real file, and corrupted header fields, give errors naming the file and
/// the field, never a panic.
#[test]
fn malformed_files_are_errors() {
    let bytes = std::fs::read(data_dir().join("S001R03.edf")).unwrap();
    for cut in (0..17_000)
        .step_by(97)
        .chain([bytes.len() - 1, bytes.len() - 20_640])
    {
        let e = EdfFile::parse(&bytes[..cut], "cut.edf").unwrap_err();
        assert!(e.to_string().starts_with("cut.edf: "), "{e}");
    }
    let mut bad = bytes.clone();
    bad[236..244].copy_from_slice(b"abc     ");
    let e = EdfFile::parse(&bad, "bad.edf").unwrap_err();
    assert!(e.what.contains("number of data records"), "{e}");
    let mut bad = bytes.clone();
    bad[300] = 0xff;
    assert!(
        EdfFile::parse(&bad, "bad.edf")
            .unwrap_err()
            .what
            .contains("printable ASCII")
    );
    let mut lcg = stack_prng::Lcg::new(1);
    for len in [0, 10, 256, 300, 1000, 20_000] {
        let noise: Vec<u8> = (0..len).map(|_| (lcg.next_u64() >> 56) as u8).collect();
        assert!(EdfFile::parse(&noise, "noise.edf").is_err());
    }
    assert!(
        EdfFile::read(std::path::Path::new("/nonexistent.edf"))
            .unwrap_err()
            .what
            .contains("cannot read")
    );
}

/// Header, samples and annotations of all twelve S001 files against pyedflib (cross-checked with
/// mne and a raw numpy parse): tests/golden/eegmmidb_s001.json from tools/reference/make_edf_golden.py.
#[test]
fn all_s001_files_match_pyedflib() {
    let g: EdfGolden = stack_golden::load("eegmmidb_s001.json");
    assert_eq!(g.files.len(), 12);
    for (name, want) in &g.files {
        let f = EdfFile::read(&data_dir().join(name)).unwrap();
        let h = &f.header;
        let wh = &want.header;
        assert_eq!(
            (&h.patient, &h.recording, &h.start_date, &h.start_time),
            (&wh.patient, &wh.recording, &wh.startdate, &wh.starttime),
            "{name}"
        );
        assert_eq!(
            (h.header_bytes, h.n_records, &h.reserved),
            (wh.header_bytes, wh.n_records, &wh.reserved),
            "{name}"
        );
        assert_eq!(h.signals.len(), wh.signals.len());
        for (s, w) in h.signals.iter().zip(&wh.signals) {
            assert_eq!(
                (&s.label, &s.physical_dimension, &s.prefilter),
                (&w.label, &w.physical_dimension, &w.prefilter),
                "{name}"
            );
            assert_eq!(
                (
                    s.physical_min,
                    s.physical_max,
                    s.digital_min,
                    s.digital_max,
                    s.samples_per_record
                ),
                (
                    w.physical_min,
                    w.physical_max,
                    w.digital_min,
                    w.digital_max,
                    w.samples_per_record
                ),
                "{name} {}",
                s.label
            );
        }
        for label in &g.electrodes {
            let ws = &want.samples[label];
            let i = f.signal_index(label).unwrap();
            assert_eq!(i, ws.signal_index, "{name} {label}");
            let x = f.physical(i).unwrap();
            assert_eq!(x.len(), ws.n_samples);
            for (&k, &v) in want.sample_indices.iter().zip(&ws.values) {
                assert_eq!(x[k], v, "{name} {label} sample {k}");
            }
            // Integer-valued samples: the sums are exact.
            assert_eq!(x.iter().sum::<f64>(), ws.sum, "{name} {label}");
            assert_eq!(
                x.iter().map(|v| v * v).sum::<f64>(),
                ws.sum_sq,
                "{name} {label}"
            );
        }
        assert_eq!(f.annotations.len(), want.annotations.len(), "{name}");
        for (a, w) in f.annotations.iter().zip(&want.annotations) {
            assert_eq!(
                (a.onset_s, a.duration_s, a.text.as_str()),
                (w.onset_s, w.duration_s, w.text.as_str()),
                "{name}"
            );
        }
    }
}

/// Header fields and annotations that would panic the readers
/// ("capacity overflow") or were accepted are refused, naming the field.
#[test]
fn out_of_range_header_fields_and_annotations_are_refused() {
    let bytes = std::fs::read(data_dir().join("S001R03.edf")).unwrap();
    assert!(EdfFile::parse(&bytes, "ok.edf").is_ok());
    let ns = 65;
    // The start of signal 0's field `k` (bytes 256.. hold the per-signal arrays).
    let field = |offset_per_signal: usize| 256 + offset_per_signal * ns;
    let put = |at: usize, len: usize, text: &str| {
        let mut b = bytes.clone();
        let mut v = text.as_bytes().to_vec();
        v.resize(len, b' ');
        b[at..at + len].copy_from_slice(&v);
        b
    };
    let cases: [(usize, usize, &str, &str); 7] = [
        (
            field(216),
            8,
            "1e20",
            "number of samples in each data record",
        ),
        (
            field(216),
            8,
            "160.5",
            "number of samples in each data record",
        ),
        (
            field(216),
            8,
            "-160",
            "number of samples in each data record",
        ),
        (field(104), 8, "-1e308", "physical minimum"),
        (field(112), 8, "1e308", "physical maximum"),
        (field(120), 8, "-99999", "digital minimum"),
        (244, 8, "1e-300", "number of samples in each data record"),
    ];
    for (at, len, text, what) in cases {
        let e = EdfFile::parse(&put(at, len, text), "bad.edf").unwrap_err();
        assert!(e.what.contains(what), "{text}: {e}");
    }
    // The annotation bytes of record 0 (after 64 signals x 160 samples x 2 bytes).
    let ann = 256 * 66 + 64 * 160 * 2;
    let tal = |t: &str| {
        let mut b = bytes.clone();
        let mut v = format!("+0\x14\x14\x00{t}").into_bytes();
        v.resize(160, 0);
        b[ann..ann + 160].copy_from_slice(&v);
        b
    };
    assert!(EdfFile::parse(&tal("+0\x154.2\x14T0\x14\x00"), "ok.edf").is_ok());
    for (t, what) in [
        ("+NaN\x154.2\x14T0\x14\x00", "onset"),
        ("-5\x154.2\x14T0\x14\x00", "onset"),
        ("+1e300\x154.2\x14T0\x14\x00", "onset"),
        ("+0\x151e9\x14T0\x14\x00", "duration"),
        ("+0\x15inf\x14T0\x14\x00", "duration"),
    ] {
        let e = EdfFile::parse(&tal(t), "bad.edf").unwrap_err();
        assert!(e.what.contains(what), "{t:?}: {e}");
    }
}
