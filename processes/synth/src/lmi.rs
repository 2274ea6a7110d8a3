//! Matrices affine in decision variables, and a semidefinite program over them on Clarabel's
//! PSD cone: the machinery of the bounded-real-lemma LMI (seed 001 eq. 19, youla.md).

use crate::SynthError;
use crate::conic::svec;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

/// A matrix M(x) = M0 + Σ_k x_k M_k, stored entry-wise (row-major) as sparse term lists.
#[derive(Debug, Clone)]
pub struct Affine {
    rows: usize,
    cols: usize,
    terms: Vec<Vec<(usize, f64)>>,
    constant: DMatrix<f64>,
}

fn compress(t: &mut Vec<(usize, f64)>) {
    t.sort_by_key(|x| x.0);
    let mut out: Vec<(usize, f64)> = Vec::with_capacity(t.len());
    for &(k, v) in t.iter() {
        match out.last_mut() {
            Some(last) if last.0 == k => last.1 += v,
            _ => out.push((k, v)),
        }
    }
    out.retain(|x| x.1 != 0.0);
    *t = out;
}

impl Affine {
    /// The zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            terms: vec![Vec::new(); rows * cols],
            constant: DMatrix::zeros(rows, cols),
        }
    }

    /// A constant matrix.
    pub fn constant(m: &DMatrix<f64>) -> Self {
        Self {
            constant: m.clone(),
            ..Self::zeros(m.nrows(), m.ncols())
        }
    }

    /// Dimensions.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    fn entry(&self, i: usize, j: usize) -> &[(usize, f64)] {
        &self.terms[i * self.cols + j]
    }

    /// x·M added: M(x) += Σ over entries of `mat`, one variable per entry, by `index(i, j)`.
    fn from_index(rows: usize, cols: usize, index: impl Fn(usize, usize) -> usize) -> Self {
        let mut a = Self::zeros(rows, cols);
        for i in 0..rows {
            for j in 0..cols {
                a.terms[i * cols + j].push((index(i, j), 1.0));
            }
        }
        a
    }

    /// Left product L · M(x).
    pub fn left(&self, l: &DMatrix<f64>) -> Self {
        assert_eq!(l.ncols(), self.rows, "Affine::left shape");
        let mut out = Self::zeros(l.nrows(), self.cols);
        out.constant = l * &self.constant;
        for i in 0..l.nrows() {
            for k in 0..self.rows {
                let c = l[(i, k)];
                if c == 0.0 {
                    continue;
                }
                for j in 0..self.cols {
                    let src = &self.terms[k * self.cols + j];
                    out.terms[i * self.cols + j].extend(src.iter().map(|&(v, x)| (v, c * x)));
                }
            }
        }
        out.terms.iter_mut().for_each(compress);
        out
    }

    /// Right product M(x) · R.
    pub fn right(&self, r: &DMatrix<f64>) -> Self {
        self.transpose().left(&r.transpose()).transpose()
    }

    /// Transpose.
    pub fn transpose(&self) -> Self {
        let mut out = Self::zeros(self.cols, self.rows);
        out.constant = self.constant.transpose();
        for i in 0..self.rows {
            for j in 0..self.cols {
                out.terms[j * self.rows + i] = self.terms[i * self.cols + j].clone();
            }
        }
        out
    }

    /// Sum.
    pub fn plus(&self, o: &Self) -> Self {
        assert_eq!(self.shape(), o.shape(), "Affine::plus shape");
        let mut out = self.clone();
        out.constant += &o.constant;
        for (t, s) in out.terms.iter_mut().zip(&o.terms) {
            t.extend_from_slice(s);
            compress(t);
        }
        out
    }

    /// Difference.
    pub fn minus(&self, o: &Self) -> Self {
        self.plus(&o.scaled(-1.0))
    }

    /// Scalar multiple.
    pub fn scaled(&self, s: f64) -> Self {
        let mut out = self.clone();
        out.constant *= s;
        out.terms
            .iter_mut()
            .for_each(|t| t.iter_mut().for_each(|x| x.1 *= s));
        out
    }

    /// The value at x.
    pub fn value(&self, x: &[f64]) -> DMatrix<f64> {
        let mut m = self.constant.clone();
        for i in 0..self.rows {
            for j in 0..self.cols {
                m[(i, j)] += self.entry(i, j).iter().map(|&(k, c)| c * x[k]).sum::<f64>();
            }
        }
        m
    }
}

/// The decision variables of a program, allocated in blocks.
#[derive(Debug, Default)]
pub struct Variables {
    count: usize,
}

/// A block of variables.
#[derive(Debug, Clone, Copy)]
pub struct Block {
    offset: usize,
    rows: usize,
    cols: usize,
    symmetric: bool,
}

impl Variables {
    /// A full rows x cols matrix variable.
    pub fn full(&mut self, rows: usize, cols: usize) -> Block {
        let b = Block {
            offset: self.count,
            rows,
            cols,
            symmetric: false,
        };
        self.count += rows * cols;
        b
    }

    /// A symmetric n x n matrix variable.
    pub fn symmetric(&mut self, n: usize) -> Block {
        let b = Block {
            offset: self.count,
            rows: n,
            cols: n,
            symmetric: true,
        };
        self.count += n * (n + 1) / 2;
        b
    }

    /// Total number of scalar variables.
    pub fn count(&self) -> usize {
        self.count
    }
}

impl Block {
    fn index(&self, i: usize, j: usize) -> usize {
        if self.symmetric {
            let (i, j) = if i <= j { (i, j) } else { (j, i) };
            self.offset + j * (j + 1) / 2 + i
        } else {
            self.offset + i * self.cols + j
        }
    }

    /// Index of a 1 x 1 block's variable.
    pub fn value_index(&self) -> usize {
        self.index(0, 0)
    }

    /// The block as an affine matrix.
    pub fn expr(&self) -> Affine {
        Affine::from_index(self.rows, self.cols, |i, j| self.index(i, j))
    }

    /// Its value in a solution vector.
    pub fn value(&self, x: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(self.rows, self.cols, |i, j| x[self.index(i, j)])
    }

    /// The block times the identity (a scalar variable γ as γ I).
    pub fn times_identity(&self, n: usize) -> Affine {
        let mut a = Affine::zeros(n, n);
        for i in 0..n {
            a.terms[i * n + i].push((self.index(0, 0), 1.0));
        }
        a
    }
}

/// A symmetric block matrix of affine blocks; `None` blocks are zero; only i <= j are read.
pub struct BlockLmi {
    sizes: Vec<usize>,
    blocks: Vec<Vec<Option<Affine>>>,
}

impl BlockLmi {
    /// An all-zero block matrix with these block sizes.
    pub fn new(sizes: Vec<usize>) -> Self {
        let k = sizes.len();
        Self {
            sizes,
            blocks: vec![vec![None; k]; k],
        }
    }

    /// Sets block (i, j), i <= j.
    pub fn set(&mut self, i: usize, j: usize, a: Affine) {
        assert!(i <= j, "BlockLmi::set: upper triangle only");
        assert_eq!(
            a.shape(),
            (self.sizes[i], self.sizes[j]),
            "BlockLmi block ({i}, {j}) shape"
        );
        self.blocks[i][j] = Some(a);
    }

    /// Side of the whole matrix.
    pub fn side(&self) -> usize {
        self.sizes.iter().sum()
    }

    /// Its value (symmetric).
    pub fn value(&self, x: &[f64]) -> DMatrix<f64> {
        let n = self.side();
        let off: Vec<usize> = self.offsets();
        let mut m = DMatrix::zeros(n, n);
        for (i, row) in self.blocks.iter().enumerate() {
            for (j, b) in row.iter().enumerate() {
                if let Some(b) = b {
                    let v = b.value(x);
                    m.view_mut((off[i], off[j]), v.shape()).copy_from(&v);
                    if i != j {
                        m.view_mut((off[j], off[i]), (v.ncols(), v.nrows()))
                            .copy_from(&v.transpose());
                    }
                }
            }
        }
        m
    }

    fn offsets(&self) -> Vec<usize> {
        self.sizes
            .iter()
            .scan(0, |acc, &s| {
                let o = *acc;
                *acc += s;
                Some(o)
            })
            .collect()
    }
}

/// min c'x subject to every `lmis[i](x) ⪰ 0`, on Clarabel.
pub struct Sdp {
    /// Number of variables.
    pub nvar: usize,
    /// Linear objective.
    pub cost: Vec<f64>,
    /// The LMIs.
    pub lmis: Vec<BlockLmi>,
    /// Clarabel's direct solver: "faer" (supernodal; the default here) or "qdldl".
    pub direct_solver: &'static str,
    /// Strictness margin δ: every LMI is imposed as M(x) ⪰ δ I (the bounded real lemma needs
    /// M ≻ 0; on the boundary a singular X1 or S would make γ meaningless).
    pub margin: f64,
}

/// What Clarabel returned.
#[derive(Debug, Clone)]
pub struct SdpSolution {
    /// x.
    pub x: Vec<f64>,
    /// c'x.
    pub objective: f64,
    /// Solver status name.
    pub status: String,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solve time, s.
    pub solve_time_s: f64,
}

impl Sdp {
    /// Solves with Clarabel (tight tolerances); `verbose` prints Clarabel's iteration log.
    pub fn solve(&self, verbose: bool) -> Result<SdpSolution, SynthError> {
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::new();
        let mut cones = Vec::new();
        let mut base = 0;
        for lmi in &self.lmis {
            let side = lmi.side();
            let off = lmi.offsets();
            let nsvec = side * (side + 1) / 2;
            b.extend(std::iter::repeat_n(0.0, nsvec));
            for (bi, row) in lmi.blocks.iter().enumerate() {
                for (bj, blk) in row.iter().enumerate() {
                    let Some(blk) = blk else { continue };
                    let (r, c) = blk.shape();
                    for i in 0..r {
                        for j in 0..c {
                            let (gi, gj) = (off[bi] + i, off[bj] + j);
                            if bi == bj && gi > gj {
                                continue; // diagonal block: its upper triangle only
                            }
                            let (idx, f) = svec(gi, gj);
                            b[base + idx] += f * blk.constant[(i, j)];
                            for &(k, v) in blk.entry(i, j) {
                                rows.push(base + idx);
                                cols.push(k);
                                vals.push(-f * v);
                            }
                        }
                    }
                }
            }
            for i in 0..side {
                b[base + svec(i, i).0] -= self.margin;
            }
            cones.push(SupportedConeT::PSDTriangleConeT(side));
            base += nsvec;
        }
        let a = CscMatrix::new_from_triplets(base, self.nvar, rows, cols, vals);
        let p = CscMatrix::new(self.nvar, self.nvar, vec![0; self.nvar + 1], vec![], vec![]);
        let settings = DefaultSettingsBuilder::default()
            .verbose(verbose)
            .tol_gap_abs(1e-9)
            .tol_gap_rel(1e-9)
            .tol_feas(1e-9)
            .max_iter(300)
            // A PSD cone of side 88 makes a dense KKT block; faer's supernodal LDL is ~5x
            // faster on it than QDLDL.
            .direct_solve_method(self.direct_solver.to_string())
            .build()
            .map_err(|e| SynthError::Solver(format!("{e:?}")))?;
        let mut solver = DefaultSolver::new(&p, &self.cost, &a, &b, &cones, settings)
            .map_err(|e| SynthError::Solver(format!("{e:?}")))?;
        solver.solve();
        let sol = &solver.solution;
        // A stalled solve still returns its last (primal feasible to the stated residual)
        // iterate; the caller verifies it independently.
        match sol.status {
            SolverStatus::Solved
            | SolverStatus::AlmostSolved
            | SolverStatus::NumericalError
            | SolverStatus::InsufficientProgress
            | SolverStatus::MaxIterations => {}
            other => return Err(SynthError::Solver(format!("Clarabel: {other:?}"))),
        }
        if sol.x.iter().any(|v| !v.is_finite()) {
            return Err(SynthError::Solver(format!(
                "Clarabel: {:?} with a non-finite iterate",
                sol.status
            )));
        }
        Ok(SdpSolution {
            x: sol.x.clone(),
            objective: sol.obj_val,
            status: format!("{:?}", sol.status),
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
        })
    }
}
