//! The online controller of seed 001: a fixed discrete linear system (observer + gain + Youla
//! parameter, already combined by `stack synth`) stepped once per sample.
//!
//! xc(k+1) = A xc(k) + B [z(k) − z0; r(k) − r0],  u(k) = u0 + C xc(k) + D [z(k) − z0; r(k) − r0]
//! with z the measurement (motor angles, link accelerations), r the motor-angle set-point and
//! (z0, r0, u0) the operating point of the linearisation (seed 001 eq. 3).

use serde::{Deserialize, Serialize};

/// Version of the controller file format.
pub const FILE_VERSION: u32 = 1;

/// One synthesised controller, ready to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearController {
    /// Name (lqg, mpc0, rmpc0, rmpc1, rmpc1r).
    pub name: String,
    /// What it is, for people.
    pub description: String,
    /// A (n x n), row-major rows.
    pub a: Vec<Vec<f64>>,
    /// B (n x (nz + nr)).
    pub b: Vec<Vec<f64>>,
    /// C (nu x n).
    pub c: Vec<Vec<f64>>,
    /// D (nu x (nz + nr)).
    pub d: Vec<Vec<f64>>,
}

/// The file `stack synth` writes and the mpc process loads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFile {
    /// [`FILE_VERSION`].
    pub version: u32,
    /// Sampling period, s.
    pub ts: f64,
    /// Measurement at the operating point (nz).
    pub z0: Vec<f64>,
    /// Set-point at the operating point (nr).
    pub r0: Vec<f64>,
    /// Input at the operating point (nu).
    pub u0: Vec<f64>,
    /// Plant state at the operating point (for initialising simulations).
    pub x0: Vec<f64>,
    /// The controllers.
    pub controllers: Vec<LinearController>,
    /// Synthesis report (γ of each LMI, verified H∞ norms, timings), free-form.
    pub report: serde_json::Value,
}

/// Why a controller file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FixedError {
    /// Wrong version, shapes or non-finite numbers.
    #[error("{0}")]
    Invalid(String),
}

/// Why the controller file cannot be loaded; every message starts with the file.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file cannot be read.
    #[error("{file}: cannot read ({source}); run `stack synth` on the config first")]
    Read {
        /// The file.
        file: std::path::PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Not JSON of the controller file's shape.
    #[error("{file}: {source}")]
    Parse {
        /// The file.
        file: std::path::PathBuf,
        /// The parser's error (with line and column).
        #[source]
        source: serde_json::Error,
    },
    /// Parsed, but not a usable file (version, shapes, non-finite numbers).
    #[error("{file}: {source}")]
    Invalid {
        /// The file.
        file: std::path::PathBuf,
        /// What is wrong.
        #[source]
        source: FixedError,
    },
}

impl ControllerFile {
    /// Checks version, shapes and finiteness of every controller.
    pub fn validate(&self) -> Result<(), FixedError> {
        if self.version != FILE_VERSION {
            return Err(FixedError::Invalid(format!(
                "version: expected {FILE_VERSION}, found {}",
                self.version
            )));
        }
        if !(self.ts > 0.0 && self.ts.is_finite()) {
            return Err(FixedError::Invalid(format!(
                "ts: expected > 0, found {}",
                self.ts
            )));
        }
        for c in &self.controllers {
            Stepper::new(self, c)?;
        }
        Ok(())
    }

    /// Reads, parses and validates the controller file at `path`; errors name the file.
    pub fn load(path: &std::path::Path) -> Result<Self, LoadError> {
        let text = std::fs::read_to_string(path).map_err(|source| LoadError::Read {
            file: path.to_path_buf(),
            source,
        })?;
        let file: Self = serde_json::from_str(&text).map_err(|source| LoadError::Parse {
            file: path.to_path_buf(),
            source,
        })?;
        file.validate().map_err(|source| LoadError::Invalid {
            file: path.to_path_buf(),
            source,
        })?;
        Ok(file)
    }

    /// The controller called `name`.
    pub fn controller(&self, name: &str) -> Result<&LinearController, FixedError> {
        self.controllers
            .iter()
            .find(|c| c.name == name)
            .ok_or_else(|| {
                let names: Vec<&str> = self.controllers.iter().map(|c| c.name.as_str()).collect();
                FixedError::Invalid(format!(
                    "controller {name:?}: not in the file (it has {names:?})"
                ))
            })
    }
}

/// A controller being run: dense row-major matrices and its state.
#[derive(Debug, Clone)]
pub struct Stepper {
    n: usize,
    nin: usize,
    nu: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    offset_in: Vec<f64>,
    u0: Vec<f64>,
    x: Vec<f64>,
    next: Vec<f64>,
    input: Vec<f64>,
}

fn flatten(m: &[Vec<f64>], rows: usize, cols: usize, what: &str) -> Result<Vec<f64>, FixedError> {
    if m.len() != rows || m.iter().any(|r| r.len() != cols) {
        return Err(FixedError::Invalid(format!(
            "{what}: expected {rows} x {cols}"
        )));
    }
    let v: Vec<f64> = m.iter().flatten().copied().collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(FixedError::Invalid(format!("{what}: not finite")));
    }
    Ok(v)
}

impl Stepper {
    /// Checks the shapes of `c` against the file's operating point and starts at xc = 0.
    pub fn new(file: &ControllerFile, c: &LinearController) -> Result<Self, FixedError> {
        let n = c.a.len();
        let (nz, nr, nu) = (file.z0.len(), file.r0.len(), file.u0.len());
        let nin = nz + nr;
        let ctx = |m: &str| format!("controller {:?} {m}", c.name);
        let a = flatten(&c.a, n, n, &ctx("a"))?;
        let b = flatten(&c.b, n, nin, &ctx("b"))?;
        let cm = flatten(&c.c, nu, n, &ctx("c"))?;
        let d = flatten(&c.d, nu, nin, &ctx("d"))?;
        let mut offset_in = file.z0.clone();
        offset_in.extend_from_slice(&file.r0);
        Ok(Self {
            n,
            nin,
            nu,
            a,
            b,
            c: cm,
            d,
            offset_in,
            u0: file.u0.clone(),
            x: vec![0.0; n],
            next: vec![0.0; n],
            input: vec![0.0; nin],
        })
    }

    /// Number of controller states.
    pub fn order(&self) -> usize {
        self.n
    }

    /// One sample: measurement z, set-point r -> input u (written into `u`).
    pub fn step(&mut self, z: &[f64], r: &[f64], u: &mut [f64]) -> Result<(), FixedError> {
        if z.len() + r.len() != self.nin || u.len() != self.nu {
            return Err(FixedError::Invalid(format!(
                "step: expected {} inputs and {} outputs, got {} and {}",
                self.nin,
                self.nu,
                z.len() + r.len(),
                u.len()
            )));
        }
        for (i, v) in z.iter().chain(r.iter()).enumerate() {
            if !v.is_finite() {
                return Err(FixedError::Invalid(format!(
                    "step: input {i} is not finite"
                )));
            }
            self.input[i] = v - self.offset_in[i];
        }
        let (n, nin) = (self.n, self.nin);
        for (i, ui) in u.iter_mut().enumerate() {
            let mut s = self.u0[i];
            s += dot(&self.c[i * n..(i + 1) * n], &self.x);
            s += dot(&self.d[i * nin..(i + 1) * nin], &self.input);
            *ui = s;
        }
        for i in 0..n {
            self.next[i] = dot(&self.a[i * n..(i + 1) * n], &self.x)
                + dot(&self.b[i * nin..(i + 1) * nin], &self.input);
        }
        std::mem::swap(&mut self.x, &mut self.next);
        Ok(())
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file() -> ControllerFile {
        // A first-order integrator controller: xc+ = xc + (r - z), u = u0 + 2 xc + 0.5 (r - z).
        ControllerFile {
            version: FILE_VERSION,
            ts: 0.005,
            z0: vec![1.0],
            r0: vec![1.0],
            u0: vec![10.0],
            x0: vec![],
            controllers: vec![LinearController {
                name: "pi".into(),
                description: "test".into(),
                a: vec![vec![1.0]],
                b: vec![vec![-1.0, 1.0]],
                c: vec![vec![2.0]],
                d: vec![vec![-0.5, 0.5]],
            }],
            report: serde_json::Value::Null,
        }
    }

    #[test]
    fn steps_the_state_space() {
        let f = file();
        let mut s = Stepper::new(&f, f.controller("pi").unwrap()).unwrap();
        let mut u = [0.0];
        s.step(&[1.0], &[2.0], &mut u).unwrap(); // e = 1: u = 10 + 0 + 0.5
        assert_eq!(u[0], 10.5);
        s.step(&[1.0], &[2.0], &mut u).unwrap(); // xc = 1: u = 10 + 2 + 0.5
        assert_eq!(u[0], 12.5);
    }

    #[test]
    fn rejects_bad_files_and_inputs() {
        let mut f = file();
        f.controllers[0].b = vec![vec![1.0]];
        assert!(
            f.validate()
                .unwrap_err()
                .to_string()
                .contains("controller \"pi\" b")
        );
        let f = file();
        assert!(
            f.controller("lqg")
                .unwrap_err()
                .to_string()
                .contains("[\"pi\"]")
        );
        let mut s = Stepper::new(&f, &f.controllers[0]).unwrap();
        let mut u = [0.0];
        assert!(s.step(&[f64::NAN], &[0.0], &mut u).is_err());
        assert!(s.step(&[0.0, 1.0], &[0.0], &mut u).is_err());
        let mut f = file();
        f.version = 7;
        assert!(f.validate().unwrap_err().to_string().contains("version"));
    }

    #[test]
    fn a_file_that_cannot_be_read_is_named_with_the_next_step() {
        let e = ControllerFile::load(std::path::Path::new("/nonexistent/controllers.json"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("/nonexistent/controllers.json: cannot read (")
                && e.ends_with("); run `stack synth` on the config first"),
            "{e}"
        );
    }
}
