//! Small dense linear algebra on column-major slices, without allocation: the kernels of the
//! specialised solvers (minimax-rt's and minimax-exact's barrier Newton steps, the nominal QP's
//! active-set steps), whose matrices are a few dozen rows and are factorised many times per MPC
//! step.
//!
//! A matrix of n rows is a slice with element (i, j) at `i + j * n`. The products accumulate
//! 4 x 4 blocks in registers and the Cholesky factorisation updates in panels, so the compiler
//! vectorises them. Each public kernel is one generic body compiled twice: portable (SSE2
//! multiply and add), and with AVX2 and fused multiply-add, taken at run time when the CPU has
//! them ([`wide`]). Fused products round once instead of twice, so the two differ in the last
//! bits only; the tests check both against nalgebra.

/// One multiply-add, a b + c: two roundings ([`Plain`]) or one ([`Fused`]).
trait MulAdd {
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

/// a b + c as a multiply and an add (every x86-64 CPU).
struct Plain;

/// a b + c as one fused instruction (with `target_feature = "fma"`; elsewhere a slow call).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
struct Fused;

impl MulAdd for Plain {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// Set by [`force_portable`]: the kernels run their portable build even where the CPU has AVX2.
static PORTABLE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// True when the kernels run their AVX2 + FMA build (the CPU's features are checked once, then
/// a load).
pub fn wide() -> bool {
    if PORTABLE.load(std::sync::atomic::Ordering::Relaxed) {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Runs every kernel of this process in its portable build from now on (`true`), or lets them
/// take the AVX2 + FMA build again where the CPU has it (`false`): for the benchmark, which
/// times both in one run. Results differ in the last bits only.
pub fn force_portable(on: bool) {
    PORTABLE.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// A public kernel that runs its generic body `$body` as the AVX2 + FMA build when the CPU has
/// it, else the portable one.
macro_rules! dispatched {
    ($(#[$doc:meta])* pub fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $body:ident;) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                fn build($($arg: $ty),*) $(-> $ret)? {
                    $body::<Fused>($($arg),*)
                }
                if wide() {
                    // SAFETY: `wide` checked that this CPU has AVX2 and FMA.
                    return unsafe { build($($arg),*) };
                }
            }
            $body::<Plain>($($arg),*)
        }
    };
}

/// Dot product of two equally long slices (four accumulators; portable, for the short loops
/// of the callers).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    dot_in::<Plain>(a, b)
}

#[inline(always)]
fn dot_in<A: MulAdd>(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let (ha, ta) = a.as_chunks::<4>();
    let (hb, tb) = b.as_chunks::<4>();
    for (x, y) in ha.iter().zip(hb) {
        for l in 0..4 {
            acc[l] = A::mul_add(x[l], y[l], acc[l]);
        }
    }
    let tail = ta
        .iter()
        .zip(tb)
        .fold(0.0, |s, (x, y)| A::mul_add(*x, *y, s));
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// y += alpha x (portable, for the short loops of the callers).
#[inline]
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    axpy_in::<Plain>(alpha, x, y)
}

#[inline(always)]
fn axpy_in<A: MulAdd>(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = A::mul_add(alpha, *xi, *yi);
    }
}

/// y += sum_q c_q x_q over W columns in one pass over y.
#[inline(always)]
fn axpy_columns<A: MulAdd, const W: usize>(c: [f64; W], x: [&[f64]; W], y: &mut [f64]) {
    let n = y.len();
    let x: [&[f64]; W] = std::array::from_fn(|q| &x[q][..n]);
    for i in 0..n {
        let mut s = y[i];
        for q in 0..W {
            s = A::mul_add(c[q], x[q][i], s);
        }
        y[i] = s;
    }
}

dispatched! {
    /// In-place Cholesky factorisation of the n x n symmetric matrix in `a` (its lower triangle
    /// is read): afterwards the lower triangle holds L with a = L L'. The strict upper triangle
    /// is left as it was. False if a pivot is not positive (the matrix is not positive
    /// definite, or not finite).
    ///
    /// Blocked by panels of eight columns: a panel is factorised left-looking within itself,
    /// then the trailing lower triangle takes the panel's rank-8 update in one pass per column,
    /// which reads and writes each trailing column once per panel instead of once per column.
    pub fn cholesky(a: &mut [f64], n: usize) -> bool = cholesky_in;
}

#[inline(always)]
fn cholesky_in<A: MulAdd>(a: &mut [f64], n: usize) -> bool {
    const PANEL: usize = 8;
    debug_assert!(a.len() >= n * n);
    let mut kb = 0;
    while kb < n {
        let w = (n - kb).min(PANEL);
        for k in kb..kb + w {
            // The updates of this panel's earlier columns to column k (rows k..n).
            for q in kb..k {
                let lkq = a[k + q * n];
                if lkq != 0.0 {
                    let (left, right) = a.split_at_mut(k * n);
                    axpy_in::<A>(-lkq, &left[q * n + k..q * n + n], &mut right[k..n]);
                }
            }
            let d = a[k + k * n];
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let s = d.sqrt();
            a[k + k * n] = s;
            let inv = 1.0 / s;
            for x in &mut a[k * n + k + 1..k * n + n] {
                *x *= inv;
            }
        }
        // Rank-w update of the trailing lower triangle, one column at a time.
        for j in kb + w..n {
            let (left, right) = a.split_at_mut(j * n);
            let col = |q: usize| &left[q * n + j..q * n + n];
            let coef = |q: usize| left[j + q * n];
            let y = &mut right[j..n];
            if w == PANEL {
                axpy_columns::<A, PANEL>(
                    std::array::from_fn(|q| -coef(kb + q)),
                    std::array::from_fn(|q| col(kb + q)),
                    y,
                );
            } else {
                for q in kb..kb + w {
                    axpy_in::<A>(-coef(q), col(q), y);
                }
            }
        }
        kb += w;
    }
    true
}

/// Solves L y = b in place (b becomes y), L the lower triangle of `l` (n x n).
#[inline(always)]
fn solve_lower_in<A: MulAdd>(l: &[f64], n: usize, b: &mut [f64]) {
    for j in 0..n {
        let yj = b[j] / l[j + j * n];
        b[j] = yj;
        if yj != 0.0 {
            axpy_in::<A>(-yj, &l[j * n + j + 1..j * n + n], &mut b[j + 1..n]);
        }
    }
}

/// Solves L' x = y in place (y becomes x), L the lower triangle of `l` (n x n).
#[inline(always)]
fn solve_lower_transposed_in<A: MulAdd>(l: &[f64], n: usize, b: &mut [f64]) {
    for j in (0..n).rev() {
        let s = dot_in::<A>(&l[j * n + j + 1..j * n + n], &b[j + 1..n]);
        b[j] = (b[j] - s) / l[j + j * n];
    }
}

dispatched! {
    /// Solves (L L') x = b in place.
    pub fn solve_cholesky(l: &[f64], n: usize, b: &mut [f64]) = solve_cholesky_in;
}

#[inline(always)]
fn solve_cholesky_in<A: MulAdd>(l: &[f64], n: usize, b: &mut [f64]) {
    solve_lower_in::<A>(l, n, b);
    solve_lower_transposed_in::<A>(l, n, b);
}

/// log det(L L') = 2 sum log L_ii.
pub fn logdet_cholesky(l: &[f64], n: usize) -> f64 {
    2.0 * (0..n).map(|i| l[i + i * n].ln()).sum::<f64>()
}

dispatched! {
    /// The inverse (L L')^{-1} into `out` (n x n, both triangles filled), through U = L^{-T} in
    /// `tmp` (n x n scratch).
    ///
    /// Column i of U is row i of L^{-1}: U e_i = (e_i - sum_{k<i} L_ik U e_k) / L_ii, eight
    /// earlier columns at a time; then (L L')^{-1} = U U', whose 4 x 4 blocks are accumulated
    /// in registers over the columns where both block rows of U can be nonzero.
    pub fn inverse_cholesky(l: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) = inverse_cholesky_in;
}

#[inline(always)]
fn inverse_cholesky_in<A: MulAdd>(l: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) {
    for i in 0..n {
        let (done, rest) = tmp.split_at_mut(i * n);
        let col = &mut rest[..n];
        col.fill(0.0);
        col[i] = 1.0;
        // U[:, k] is zero below row k: column k contributes to rows 0..=k only.
        const W: usize = 8;
        let mut k = 0;
        while k + W <= i {
            axpy_columns::<A, W>(
                std::array::from_fn(|q| -l[i + (k + q) * n]),
                std::array::from_fn(|q| &done[(k + q) * n..(k + q) * n + k + W]),
                &mut col[..k + W],
            );
            k += W;
        }
        for k in k..i {
            axpy_in::<A>(
                -l[i + k * n],
                &done[k * n..k * n + k + 1],
                &mut col[..k + 1],
            );
        }
        let inv = 1.0 / l[i + i * n];
        for x in &mut col[..=i] {
            *x *= inv;
        }
    }
    let u = &*tmp;
    let n4 = n - n % 4;
    for jb in (0..n4).step_by(4) {
        for ib in (0..=jb).step_by(4) {
            let mut acc = [[0.0f64; 4]; 4];
            for c in jb..n {
                let ui = &u[c * n + ib..c * n + ib + 4];
                let uj = &u[c * n + jb..c * n + jb + 4];
                for (q, accq) in acc.iter_mut().enumerate() {
                    for r in 0..4 {
                        accq[r] = A::mul_add(ui[r], uj[q], accq[r]);
                    }
                }
            }
            for (q, accq) in acc.iter().enumerate() {
                out[ib + (jb + q) * n..ib + (jb + q) * n + 4].copy_from_slice(accq);
            }
        }
    }
    for j in n4..n {
        for i in 0..=j {
            out[i + j * n] = (j..n).fold(0.0, |s, c| A::mul_add(u[i + c * n], u[j + c * n], s));
        }
    }
    // The lower triangle from the upper.
    for j in 0..n {
        for i in j + 1..n {
            out[i + j * n] = out[j + i * n];
        }
    }
}

dispatched! {
    /// y = A x for A of `rows` x `cols` (column-major).
    pub fn gemv(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) = gemv_in;
}

#[inline(always)]
fn gemv_in<A: MulAdd>(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    y[..rows].fill(0.0);
    for (j, &xj) in x.iter().enumerate().take(cols) {
        if xj != 0.0 {
            axpy_in::<A>(xj, &a[j * rows..(j + 1) * rows], &mut y[..rows]);
        }
    }
}

/// y = A' x for A of `rows` x `cols` (column-major).
pub fn gemv_t(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    for (j, yj) in y.iter_mut().enumerate().take(cols) {
        *yj = dot(&a[j * rows..(j + 1) * rows], &x[..rows]);
    }
}

dispatched! {
    /// C = A B for A (m x k), B (k x p), C (m x p), all column-major. Blocks of 4 x 4 of C are
    /// accumulated in registers over the whole inner dimension (four loads of A and four of B
    /// per sixteen products); the rows and columns beyond a multiple of four one by one.
    pub fn gemm(a: &[f64], m: usize, k: usize, b: &[f64], p: usize, c: &mut [f64]) = gemm_in;
}

#[inline(always)]
fn gemm_in<A: MulAdd>(a: &[f64], m: usize, k: usize, b: &[f64], p: usize, c: &mut [f64]) {
    let (m4, p4) = (m - m % 4, p - p % 4);
    for j in (0..p4).step_by(4) {
        let bj: [&[f64]; 4] = std::array::from_fn(|q| &b[(j + q) * k..(j + q + 1) * k]);
        for i in (0..m4).step_by(4) {
            let mut acc = [[0.0f64; 4]; 4];
            for l in 0..k {
                let al = &a[l * m + i..l * m + i + 4];
                for (q, accq) in acc.iter_mut().enumerate() {
                    let blq = bj[q][l];
                    for r in 0..4 {
                        accq[r] = A::mul_add(al[r], blq, accq[r]);
                    }
                }
            }
            for (q, accq) in acc.iter().enumerate() {
                c[i + (j + q) * m..i + (j + q) * m + 4].copy_from_slice(accq);
            }
        }
        for (q, bq) in bj.iter().enumerate() {
            for i in m4..m {
                c[i + (j + q) * m] = (0..k).fold(0.0, |s, l| A::mul_add(a[i + l * m], bq[l], s));
            }
        }
    }
    for j in p4..p {
        let cj = &mut c[j * m..(j + 1) * m];
        cj.fill(0.0);
        for l in 0..k {
            let blj = b[l + j * k];
            if blj != 0.0 {
                axpy_in::<A>(blj, &a[l * m..(l + 1) * m], cj);
            }
        }
    }
}

dispatched! {
    /// C = A' B for A and B of k x m where A' B is known to be symmetric (B = S A, S
    /// symmetric): the upper triangle's dot products, mirrored (half the work of the full product).
    pub fn gemm_tn_symmetric(a: &[f64], k: usize, m: usize, b: &[f64], c: &mut [f64]) = gemm_tn_symmetric_in;
}

#[inline(always)]
fn gemm_tn_symmetric_in<A: MulAdd>(a: &[f64], k: usize, m: usize, b: &[f64], c: &mut [f64]) {
    for j in 0..m {
        for i in 0..=j {
            let v = dot_in::<A>(&a[i * k..(i + 1) * k], &b[j * k..(j + 1) * k]);
            c[i + j * m] = v;
            c[j + i * m] = v;
        }
    }
}

/// A column-major copy of an nalgebra matrix.
pub fn from_nalgebra(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    m.as_slice().to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let a = DMatrix::from_fn(n, n, |_, _| rnd());
        &a * a.transpose() + DMatrix::identity(n, n) * 0.1
    }

    /// Against nalgebra's own factorisation, inverse and solves (an independent implementation),
    /// both builds: portable and fused (the fused one runs here as `f64::mul_add` calls where the
    /// CPU lacks FMA, so both are checked on any machine), and the public dispatch.
    #[test]
    fn kernels_match_nalgebra() {
        check::<Plain>();
        check::<Fused>();
        let a = spd(17, 3);
        let mut l = from_nalgebra(&a);
        assert!(cholesky(&mut l, 17));
        let mut p = from_nalgebra(&a);
        assert!(cholesky_in::<Plain>(&mut p, 17));
        let d = l
            .iter()
            .zip(&p)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-12, "dispatched vs portable: {d}");
    }

    fn check<A: MulAdd>() {
        for n in [1usize, 2, 4, 5, 8, 17, 40, 81] {
            let a = spd(n, n as u64);
            let mut l = from_nalgebra(&a);
            assert!(cholesky_in::<A>(&mut l, n));
            let want = a.clone().cholesky().unwrap();
            let wl = want.l();
            for j in 0..n {
                for i in j..n {
                    assert!(
                        (l[i + j * n] - wl[(i, j)]).abs() < 1e-12 * wl.amax(),
                        "L {n}"
                    );
                }
            }
            let b = DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
            let mut x = b.as_slice().to_vec();
            solve_cholesky_in::<A>(&l, n, &mut x);
            let xw = want.solve(&b);
            let err = (DVector::from_vec(x) - &xw).amax();
            assert!(
                err <= 1e-9 * xw.amax().max(1.0),
                "n {n}: solve error {err} of {}",
                xw.amax()
            );
            let (mut tmp, mut inv) = (vec![0.0; n * n], vec![0.0; n * n]);
            inverse_cholesky_in::<A>(&l, n, &mut tmp, &mut inv);
            let iw = want.inverse();
            assert!(
                (DMatrix::from_column_slice(n, n, &inv) - &iw).amax() <= 1e-9 * iw.amax().max(1.0)
            );
            let ld = logdet_cholesky(&l, n);
            let ldw: f64 = a
                .clone()
                .symmetric_eigenvalues()
                .iter()
                .map(|v| v.ln())
                .sum();
            assert!((ld - ldw).abs() < 1e-9 * ldw.abs().max(1.0));
            // Products.
            let c = spd(n, 99).columns(0, n.min(9)).into_owned();
            let p = c.ncols();
            let mut out = vec![0.0; n * p];
            gemm_in::<A>(a.as_slice(), n, n, c.as_slice(), p, &mut out);
            assert!((DMatrix::from_column_slice(n, p, &out) - &a * &c).amax() < 1e-12);
            // C' A C with A symmetric, from C and A C.
            let ac = &a * &c;
            let mut out = vec![0.0; p * p];
            gemm_tn_symmetric_in::<A>(c.as_slice(), n, p, ac.as_slice(), &mut out);
            let want = c.transpose() * &ac;
            assert!(
                (DMatrix::from_column_slice(p, p, &out) - &want).amax()
                    < 1e-12 * want.amax().max(1.0)
            );
            let mut y = vec![0.0; n];
            gemv_in::<A>(a.as_slice(), n, n, b.as_slice(), &mut y);
            assert!((DVector::from_vec(y.clone()) - &a * &b).amax() < 1e-12);
            gemv_t(a.as_slice(), n, n, b.as_slice(), &mut y);
            assert!((DVector::from_vec(y) - a.transpose() * &b).amax() < 1e-12);
        }
    }

    /// Negative control: an indefinite or non-finite matrix is refused.
    #[test]
    fn cholesky_refuses_indefinite_and_nan() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut a, 2));
        let mut a = vec![1.0, 0.0, 0.0, f64::NAN];
        assert!(!cholesky(&mut a, 2));
    }
}
