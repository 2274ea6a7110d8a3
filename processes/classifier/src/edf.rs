//! A small strict reader of EDF and EDF+ files (the format of the EEGMMIDB recordings): the
//! header, signals by label with physical scaling, and the EDF+ annotation channel (TALs) with
//! onsets and durations. A truncated or malformed file is an [`EdfError`] naming the file and the
//! field, never a panic.

use std::path::Path;

/// Why a file is not a usable EDF file, or cannot be written as one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {what}")]
pub struct EdfError {
    /// The file.
    pub file: String,
    /// What is wrong, naming the header field or the record (or what could not be written).
    pub what: String,
}

/// One signal's header.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalHeader {
    /// Label, trailing spaces removed (EEGMMIDB pads with dots: `C3..`).
    pub label: String,
    /// Transducer type.
    pub transducer: String,
    /// Physical dimension (`uV`).
    pub physical_dimension: String,
    /// Physical minimum.
    pub physical_min: f64,
    /// Physical maximum.
    pub physical_max: f64,
    /// Digital minimum.
    pub digital_min: i32,
    /// Digital maximum.
    pub digital_max: i32,
    /// Prefiltering.
    pub prefilter: String,
    /// Samples per data record.
    pub samples_per_record: usize,
}

impl SignalHeader {
    /// Physical value of a digital sample.
    pub fn physical(&self, digital: i16) -> f64 {
        let (dmin, dmax) = (self.digital_min as f64, self.digital_max as f64);
        (digital as f64 - dmin) * (self.physical_max - self.physical_min) / (dmax - dmin)
            + self.physical_min
    }

    /// True for the EDF+ annotation signal.
    pub fn is_annotation(&self) -> bool {
        self.label == "EDF Annotations"
    }
}

/// The file header.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Version field (`0`).
    pub version: String,
    /// Patient identification.
    pub patient: String,
    /// Recording identification.
    pub recording: String,
    /// Start date `dd.mm.yy`.
    pub start_date: String,
    /// Start time `hh.mm.ss`.
    pub start_time: String,
    /// Bytes in the header.
    pub header_bytes: usize,
    /// Reserved field (`EDF+C` / `EDF+D` for EDF+).
    pub reserved: String,
    /// Number of data records.
    pub n_records: usize,
    /// Duration of a data record, s.
    pub record_duration_s: f64,
    /// The signals, in file order.
    pub signals: Vec<SignalHeader>,
}

/// One EDF+ annotation.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    /// Onset, s from the file start.
    pub onset_s: f64,
    /// Duration, s (absent in the file: None).
    pub duration_s: Option<f64>,
    /// The text (e.g. `T0`, `T1`, `T2`).
    pub text: String,
}

/// A whole EDF file in memory.
#[derive(Debug, Clone)]
pub struct EdfFile {
    /// The header.
    pub header: Header,
    /// Digital samples per signal (annotation signals are kept as raw bytes in `annotations`).
    digital: Vec<Vec<i16>>,
    /// EDF+ annotations (timekeeping TALs with empty text are dropped).
    pub annotations: Vec<Annotation>,
}

struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
    file: &'a str,
}

impl Cursor<'_> {
    fn err(&self, what: impl Into<String>) -> EdfError {
        EdfError {
            file: self.file.to_string(),
            what: what.into(),
        }
    }

    fn field(&mut self, len: usize, name: &str) -> Result<String, EdfError> {
        let end = self.at + len;
        let raw = self.bytes.get(self.at..end).ok_or_else(|| {
            self.err(format!(
                "header truncated in field `{name}` (byte {})",
                self.at
            ))
        })?;
        self.at = end;
        if !raw.iter().all(|b| (0x20..=0x7e).contains(b)) {
            return Err(self.err(format!("field `{name}`: expected printable ASCII")));
        }
        Ok(String::from_utf8_lossy(raw).trim_end().to_string())
    }

    fn number<T: std::str::FromStr>(&mut self, len: usize, name: &str) -> Result<T, EdfError> {
        let s = self.field(len, name)?;
        s.trim()
            .parse::<T>()
            .map_err(|_| self.err(format!("field `{name}`: expected a number, found {s:?}")))
    }
}

impl EdfFile {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self, EdfError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| EdfError {
            file: file.clone(),
            what: format!("cannot read: {e}"),
        })?;
        Self::parse(&bytes, &file)
    }

    /// Parses the bytes of an EDF file; `file` names it in errors.
    pub fn parse(bytes: &[u8], file: &str) -> Result<Self, EdfError> {
        let mut c = Cursor { bytes, at: 0, file };
        let (mut header, ns) = read_fixed_header(&mut c)?;
        let fields = SignalFields::read(&mut c, ns)?;
        header.signals = (0..ns)
            .map(|i| fields.signal(i, header.record_duration_s, file))
            .collect::<Result<_, _>>()?;
        let (digital, annotations) = read_records(bytes, file, &header)?;
        Ok(Self {
            header,
            digital,
            annotations,
        })
    }

    /// Index of the signal labelled `label` (compared without trailing dots and spaces, case
    /// insensitive: `C3`, `C3..` and `c3` all name `C3..`).
    pub fn signal_index(&self, label: &str) -> Option<usize> {
        let norm = |s: &str| s.trim_end_matches(['.', ' ']).to_ascii_lowercase();
        let want = norm(label);
        self.header
            .signals
            .iter()
            .position(|s| norm(&s.label) == want)
    }

    /// Physical samples of signal `index`.
    pub fn physical(&self, index: usize) -> Option<Vec<f64>> {
        let s = self.header.signals.get(index)?;
        let d = self.digital.get(index).filter(|d| !d.is_empty())?;
        Some(d.iter().map(|&x| s.physical(x)).collect())
    }

    /// Sampling rate of signal `index`, Hz.
    pub fn sample_rate(&self, index: usize) -> Option<f64> {
        self.header
            .signals
            .get(index)
            .map(|s| s.samples_per_record as f64 / self.header.record_duration_s)
    }
}

/// Reads and checks the fixed 256-byte part of the header; returns it without its signals, and
/// the number of signals.
fn read_fixed_header(c: &mut Cursor) -> Result<(Header, usize), EdfError> {
    let version = c.field(8, "version")?;
    let patient = c.field(80, "patient")?;
    let recording = c.field(80, "recording")?;
    let start_date = c.field(8, "startdate")?;
    let start_time = c.field(8, "starttime")?;
    let header_bytes: usize = c.number(8, "number of header bytes")?;
    let reserved = c.field(44, "reserved")?;
    let n_records: i64 = c.number(8, "number of data records")?;
    let record_duration_s: f64 = c.number(8, "duration of a data record")?;
    let ns: usize = c.number(4, "number of signals")?;
    if ns == 0 || ns > 4096 {
        return Err(c.err(format!(
            "field `number of signals`: expected 1..=4096, found {ns}"
        )));
    }
    if header_bytes != 256 * (ns + 1) {
        return Err(c.err(format!(
            "field `number of header bytes`: expected {} for {ns} signals, found {header_bytes}",
            256 * (ns + 1)
        )));
    }
    if n_records < 0 {
        return Err(c.err("field `number of data records`: -1 (unknown) is not supported"));
    }
    if n_records > MAX_RECORDS {
        return Err(c.err(format!(
            "field `number of data records`: expected at most {MAX_RECORDS}, found {n_records}"
        )));
    }
    if !(record_duration_s.is_finite() && record_duration_s > 0.0 && record_duration_s <= 3600.0) {
        return Err(c.err(format!(
            "field `duration of a data record`: expected (0, 3600] s, found {record_duration_s}"
        )));
    }
    let header = Header {
        version,
        patient,
        recording,
        start_date,
        start_time,
        header_bytes,
        reserved,
        n_records: n_records as usize,
        record_duration_s,
        signals: Vec::new(),
    };
    Ok((header, ns))
}

/// The per-signal header fields as written (one entry per signal, field by field as the file
/// stores them), before they are parsed and checked.
struct SignalFields {
    labels: Vec<String>,
    transducers: Vec<String>,
    dims: Vec<String>,
    pmin: Vec<String>,
    pmax: Vec<String>,
    dmin: Vec<String>,
    dmax: Vec<String>,
    prefilters: Vec<String>,
    spr: Vec<String>,
}

impl SignalFields {
    /// Reads the `ns` signals' header fields.
    fn read(c: &mut Cursor, ns: usize) -> Result<Self, EdfError> {
        let mut per = |len: usize, name: &str| -> Result<Vec<String>, EdfError> {
            (0..ns).map(|_| c.field(len, name)).collect()
        };
        let labels = per(16, "label")?;
        let transducers = per(80, "transducer type")?;
        let dims = per(8, "physical dimension")?;
        let pmin = per(8, "physical minimum")?;
        let pmax = per(8, "physical maximum")?;
        let dmin = per(8, "digital minimum")?;
        let dmax = per(8, "digital maximum")?;
        let prefilters = per(80, "prefiltering")?;
        let spr = per(8, "number of samples in each data record")?;
        let _reserved = per(32, "signal reserved")?;
        Ok(Self {
            labels,
            transducers,
            dims,
            pmin,
            pmax,
            dmin,
            dmax,
            prefilters,
            spr,
        })
    }

    /// Signal `i`'s header, its numbers parsed and checked (ranges, and a sampling rate of at
    /// most [`MAX_SAMPLE_RATE_HZ`] for records of `record_duration_s`).
    fn signal(
        &self,
        i: usize,
        record_duration_s: f64,
        file: &str,
    ) -> Result<SignalHeader, EdfError> {
        let bad = |i: usize, name: &str, expected: &str, v: &str| EdfError {
            file: file.to_string(),
            what: format!(
                "signal {i} ({}): field `{name}`: expected {expected}, found {v:?}",
                self.labels[i]
            ),
        };
        // An 8-character field holds at most 1e8 in magnitude as written by any EDF writer.
        let num = |v: &str, name: &str, i: usize| -> Result<f64, EdfError> {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && x.abs() <= 1e8)
                .ok_or_else(|| bad(i, name, "a number in [-1e8, 1e8]", v))
        };
        let int = |v: &str, name: &str, i: usize, lo: i64, hi: i64| -> Result<i64, EdfError> {
            v.trim()
                .parse::<i64>()
                .ok()
                .filter(|x| (lo..=hi).contains(x))
                .ok_or_else(|| bad(i, name, &format!("an integer in {lo}..={hi}"), v))
        };
        let s = SignalHeader {
            label: self.labels[i].clone(),
            transducer: self.transducers[i].clone(),
            physical_dimension: self.dims[i].clone(),
            physical_min: num(&self.pmin[i], "physical minimum", i)?,
            physical_max: num(&self.pmax[i], "physical maximum", i)?,
            digital_min: int(&self.dmin[i], "digital minimum", i, -32768, 32767)? as i32,
            digital_max: int(&self.dmax[i], "digital maximum", i, -32768, 32767)? as i32,
            prefilter: self.prefilters[i].clone(),
            samples_per_record: int(
                &self.spr[i],
                "number of samples in each data record",
                i,
                1,
                MAX_SAMPLES_PER_RECORD as i64,
            )? as usize,
        };
        if s.digital_max <= s.digital_min
            || s.physical_max == s.physical_min
            || s.samples_per_record == 0
        {
            return Err(EdfError {
                file: file.to_string(),
                what: format!(
                    "signal {i} ({}): expected digital max > min, physical max != min and samples per record > 0",
                    s.label
                ),
            });
        }
        let fs = s.samples_per_record as f64 / record_duration_s;
        if fs > MAX_SAMPLE_RATE_HZ {
            return Err(bad(
                i,
                "number of samples in each data record",
                &format!(
                    "a sampling rate (samples per record / record duration {record_duration_s:e} s) of at most {MAX_SAMPLE_RATE_HZ} Hz"
                ),
                &format!("{fs:e} Hz"),
            ));
        }
        Ok(s)
    }
}

/// Reads the data records `header` declares from `bytes`: the digital samples per signal, and
/// the annotations of the EDF+ annotation signals. A file shorter than declared is an error.
fn read_records(
    bytes: &[u8],
    file: &str,
    header: &Header,
) -> Result<(Vec<Vec<i16>>, Vec<Annotation>), EdfError> {
    let Header {
        header_bytes,
        n_records,
        record_duration_s,
        ref signals,
        ..
    } = *header;
    let record_samples: usize = signals.iter().map(|s| s.samples_per_record).sum();
    let expected = n_records
        .checked_mul(record_samples)
        .and_then(|x| x.checked_mul(2))
        .and_then(|x| x.checked_add(header_bytes))
        .unwrap_or(usize::MAX);
    if bytes.len() < expected {
        return Err(EdfError {
            file: file.to_string(),
            what: format!(
                "truncated: the header declares {n_records} records ({expected} bytes), the file has {} bytes",
                bytes.len()
            ),
        });
    }
    let mut digital: Vec<Vec<i16>> = signals
        .iter()
        .map(|s| {
            if s.is_annotation() {
                vec![]
            } else {
                Vec::with_capacity(s.samples_per_record * n_records)
            }
        })
        .collect();
    let mut annotations = Vec::new();
    let mut at = header_bytes;
    for rec in 0..n_records {
        for (i, s) in signals.iter().enumerate() {
            let raw = &bytes[at..at + 2 * s.samples_per_record];
            at += 2 * s.samples_per_record;
            if s.is_annotation() {
                let total_s = n_records as f64 * record_duration_s;
                parse_tals(raw, total_s, &mut annotations).map_err(|what| EdfError {
                    file: file.to_string(),
                    what: format!("record {rec}: annotation signal: {what}"),
                })?;
            } else {
                digital[i].extend(
                    raw.chunks_exact(2)
                        .map(|b| i16::from_le_bytes([b[0], b[1]])),
                );
            }
        }
    }
    Ok((digital, annotations))
}

/// Writes an EDF+C file: `signals` (label, physical samples at `fs`, 1 count = 1 unit, range of
/// i16) in 1 s records, plus an `EDF Annotations` signal carrying `annotations` as TALs. Used for
/// synthetic recordings (demos, tests) so they flow through the same reader as real data.
pub fn write_edf_plus(
    path: &Path,
    signals: &[(&str, &[f64])],
    fs: usize,
    annotations: &[Annotation],
) -> Result<(), EdfError> {
    let n = signals.iter().map(|s| s.1.len()).min().unwrap_or(0);
    let records = n / fs;
    let ns = signals.len() + 1;
    let ann_bytes = 2 * 60;
    let field = |s: &str, len: usize| -> Vec<u8> {
        let mut b: Vec<u8> = s.bytes().take(len).collect();
        b.resize(len, b' ');
        b
    };
    let mut h = Vec::new();
    h.extend(field("0", 8));
    h.extend(field("X X X X", 80));
    h.extend(field("Startdate 01-JAN-2000 X X synthetic", 80));
    h.extend(field("01.01.00", 8));
    h.extend(field("00.00.00", 8));
    h.extend(field(&(256 * (ns + 1)).to_string(), 8));
    h.extend(field("EDF+C", 44));
    h.extend(field(&records.to_string(), 8));
    h.extend(field("1", 8));
    h.extend(field(&ns.to_string(), 4));
    let labels: Vec<&str> = signals
        .iter()
        .map(|s| s.0)
        .chain(["EDF Annotations"])
        .collect();
    let per = |f: &dyn Fn(usize) -> String, len: usize, h: &mut Vec<u8>| {
        (0..ns).for_each(|i| h.extend(field(&f(i), len)))
    };
    per(&|i| labels[i].to_string(), 16, &mut h);
    per(&|_| String::new(), 80, &mut h);
    per(
        &|i| {
            if i + 1 < ns {
                "uV".into()
            } else {
                String::new()
            }
        },
        8,
        &mut h,
    );
    per(&|_| "-32768".into(), 8, &mut h);
    per(&|_| "32767".into(), 8, &mut h);
    per(&|_| "-32768".into(), 8, &mut h);
    per(&|_| "32767".into(), 8, &mut h);
    per(&|_| String::new(), 80, &mut h);
    per(
        &|i| {
            if i + 1 < ns {
                fs.to_string()
            } else {
                (ann_bytes / 2).to_string()
            }
        },
        8,
        &mut h,
    );
    per(&|_| String::new(), 32, &mut h);
    for r in 0..records {
        for (_, x) in signals {
            for v in &x[r * fs..(r + 1) * fs] {
                h.extend((v.round().clamp(-32768.0, 32767.0) as i16).to_le_bytes());
            }
        }
        let mut tal = format!("+{r}\x14\x14\x00").into_bytes();
        for a in annotations
            .iter()
            .filter(|a| a.onset_s >= r as f64 && a.onset_s < (r + 1) as f64)
        {
            let d = a.duration_s.map(|d| format!("\x15{d}")).unwrap_or_default();
            tal.extend(format!("+{}{d}\x14{}\x14\x00", a.onset_s, a.text).into_bytes());
        }
        if tal.len() > ann_bytes {
            return Err(EdfError {
                file: path.display().to_string(),
                what: format!("too many annotations in record {r}"),
            });
        }
        tal.resize(ann_bytes, 0);
        h.extend(tal);
    }
    std::fs::write(path, h).map_err(|e| EdfError {
        file: path.display().to_string(),
        what: format!("cannot write: {e}"),
    })
}

/// The most data records a file may declare.
const MAX_RECORDS: i64 = 10_000_000;
/// The most samples per record of one signal.
const MAX_SAMPLES_PER_RECORD: usize = 1_000_000;
/// The highest sampling rate accepted, Hz.
const MAX_SAMPLE_RATE_HZ: f64 = 100_000.0;

/// Why one record's annotation bytes are not valid TALs (the caller names the file and the
/// record).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum TalError {
    /// A TAL without its time stamp.
    #[error("empty TAL")]
    Empty,
    /// The onset or the duration (`what`) is not ASCII.
    #[error("{what}: not ASCII")]
    NotAscii {
        /// `onset` or `duration`.
        what: &'static str,
    },
    /// An onset without its sign.
    #[error("onset {found:?}: expected a leading + or -")]
    Unsigned {
        /// The onset as written.
        found: String,
    },
    /// The onset or the duration (`what`) is not a number.
    #[error("{what} {found:?}: expected a number")]
    NotANumber {
        /// `onset` or `duration`.
        what: &'static str,
        /// As written.
        found: String,
    },
    /// An onset outside the recording.
    #[error("onset {onset_s}: expected within the recording, [0, {total_s}] s")]
    Onset {
        /// The onset, s.
        onset_s: f64,
        /// The recording's length, s.
        total_s: f64,
    },
    /// A duration that is negative or ends after the recording.
    #[error(
        "duration {duration_s} at onset {onset_s}: expected the annotation to end within the recording ({total_s} s)"
    )]
    Duration {
        /// The duration, s.
        duration_s: f64,
        /// Its onset, s.
        onset_s: f64,
        /// The recording's length, s.
        total_s: f64,
    },
}

/// Parses the time-stamped annotation lists (TALs) of one record's annotation bytes:
/// `+onset[\x15duration]\x14text\x14...\x14\x00`, zero-padded. Onsets and durations must be
/// finite and lie within the recording (`total_s` long, with a second of slack).
fn parse_tals(raw: &[u8], total_s: f64, out: &mut Vec<Annotation>) -> Result<(), TalError> {
    for tal in raw.split(|&b| b == 0).filter(|t| !t.is_empty()) {
        let mut parts = tal.split(|&b| b == 0x14);
        let time = parts.next().ok_or(TalError::Empty)?;
        let (onset, duration) = match time.iter().position(|&b| b == 0x15) {
            Some(p) => (&time[..p], Some(&time[p + 1..])),
            None => (time, None),
        };
        let parse = |b: &[u8], what: &'static str| -> Result<f64, TalError> {
            let s = std::str::from_utf8(b).map_err(|_| TalError::NotAscii { what })?;
            if !(s.starts_with('+') || s.starts_with('-')) && what == "onset" {
                return Err(TalError::Unsigned {
                    found: s.to_string(),
                });
            }
            s.parse::<f64>().map_err(|_| TalError::NotANumber {
                what,
                found: s.to_string(),
            })
        };
        let onset_s = parse(onset, "onset")?;
        if !(onset_s.is_finite() && (0.0..=total_s + 1.0).contains(&onset_s)) {
            return Err(TalError::Onset { onset_s, total_s });
        }
        let duration_s = match duration {
            Some(d) if !d.is_empty() => Some(parse(d, "duration")?),
            _ => None,
        };
        if let Some(d) = duration_s
            && !(d.is_finite() && d >= 0.0 && onset_s + d <= total_s + 1.0)
        {
            return Err(TalError::Duration {
                duration_s: d,
                onset_s,
                total_s,
            });
        }
        for text in parts.filter(|t| !t.is_empty()) {
            out.push(Annotation {
                onset_s,
                duration_s,
                text: String::from_utf8_lossy(text).into_owned(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
