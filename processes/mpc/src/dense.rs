//! Small dense linear algebra on column-major slices, without allocation: the kernels of the
//! specialised solvers (minimax-rt's and minimax-exact's barrier Newton steps, the nominal QP's
//! active-set steps), whose matrices are a few dozen rows and are factorised many times per MPC
//! step.
//!
//! A matrix of n rows is a slice with element (i, j) at `i + j * n`. Every product, the
//! Cholesky factorisation's trailing updates and the triangular inverse run through one
//! register tile (`tile`): two vectors of rows (four where vectors are of eight) by four
//! columns, accumulated over the inner dimension, so the compiler keeps it in registers and vectorises it. Each public kernel is one
//! generic body over the multiply-add and the vector width, compiled three times: portable
//! (SSE2, vectors of two, multiply then add), AVX2 + FMA (four) and AVX-512 + FMA (eight),
//! the widest the CPU has taken at run time ([`build`]; [`cap`] narrows it for the benchmark).
//! Fused products round once instead of twice, so the builds differ in the last bits only; the
//! tests check every width and every build this CPU runs against nalgebra.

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

/// A build of the kernels: the vector width and multiply-add they are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Build {
    /// SSE2 vectors of two, multiply then add: every x86-64 CPU (and other architectures).
    Portable = 0,
    /// AVX2 vectors of four, fused multiply-add.
    Avx2 = 1,
    /// AVX-512 vectors of eight, fused multiply-add.
    Avx512 = 2,
}

impl Build {
    /// The build's name, as the benchmark prints it.
    pub fn name(self) -> &'static str {
        match self {
            Build::Portable => "portable",
            Build::Avx2 => "AVX2 + FMA",
            Build::Avx512 => "AVX-512 + FMA",
        }
    }
}

/// Set by [`cap`]: the widest build the kernels may take.
static CAP: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(Build::Avx512 as u8);

/// The widest build this CPU runs (its features are checked once, then loads).
pub fn detected() -> Build {
    #[cfg(target_arch = "x86_64")]
    {
        let fma = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
        if fma
            && std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512vl")
            && std::is_x86_feature_detected!("avx512dq")
        {
            return Build::Avx512;
        }
        if fma {
            return Build::Avx2;
        }
    }
    Build::Portable
}

/// The build the kernels run now: the CPU's widest, at most the one set by [`cap`].
pub fn build() -> Build {
    let cap = match CAP.load(std::sync::atomic::Ordering::Relaxed) {
        0 => Build::Portable,
        1 => Build::Avx2,
        _ => Build::Avx512,
    };
    detected().min(cap)
}

/// Lets every kernel of this process take at most build `b` from now on (`Build::Avx512`: the
/// CPU's widest again): for the benchmark, which times the builds in one run. Results differ
/// in the last bits only.
pub fn cap(b: Build) {
    CAP.store(b as u8, std::sync::atomic::Ordering::Relaxed);
}

/// The floating-point operations this thread's solvers do, counted as they run: each kernel of
/// this module adds its textbook count from its dimensions (a product of m x k by k x p: 2 m k
/// p; a Cholesky factorisation of side n: n^3 / 3 + n^2 / 2 + n / 6, as LAPACK's dpotrf; the
/// inverse from it: 2 n^3 / 3 + n^2 / 2 + n / 6, as dpotri; the two triangular solves: 2 n^2),
/// and the solvers add their own loops and nalgebra products at their sites ([`add`] with
/// [`Kernel::Other`]). Divisions, square roots and logarithms count as one operation each where
/// they are counted at all; the O(n) scalar loops of the barriers are not. The counts are what
/// the algorithm needs, not what a kernel's tiles touch (a kernel skipping a zero still counts
/// it). For the benchmarks' flop rates (`bench scaling`); a per-thread add costs the kernels
/// nothing they can measure.
pub mod flops {
    use std::cell::Cell;

    /// Where an operation was counted.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Kernel {
        /// [`super::gemm`] and [`super::gemm_symmetric`].
        Gemm = 0,
        /// [`super::cholesky`].
        Cholesky = 1,
        /// [`super::inverse_cholesky`].
        Inverse = 2,
        /// [`super::solve_cholesky`].
        Solve = 3,
        /// [`super::gemv`] and [`super::gemv_t`].
        Gemv = 4,
        /// [`super::dot`] and [`super::axpy`].
        Vector = 5,
        /// A solver's own loops and nalgebra products, counted where they run.
        Other = 6,
    }

    /// Every kind, in the order of [`Counts`]' arrays.
    pub const KINDS: [Kernel; 7] = [
        Kernel::Gemm,
        Kernel::Cholesky,
        Kernel::Inverse,
        Kernel::Solve,
        Kernel::Gemv,
        Kernel::Vector,
        Kernel::Other,
    ];

    impl Kernel {
        /// The kind's name, as the benchmark prints it.
        pub fn name(self) -> &'static str {
            match self {
                Kernel::Gemm => "gemm",
                Kernel::Cholesky => "cholesky",
                Kernel::Inverse => "inverse",
                Kernel::Solve => "solve",
                Kernel::Gemv => "gemv",
                Kernel::Vector => "dot/axpy",
                Kernel::Other => "other",
            }
        }
    }

    /// Operations and calls per kind since the last [`take`].
    #[derive(Debug, Clone, Copy, Default, PartialEq)]
    pub struct Counts {
        pub flops: [f64; 7],
        pub calls: [u64; 7],
    }

    impl Counts {
        /// Every kind's operations together.
        pub fn total(&self) -> f64 {
            self.flops.iter().sum()
        }
    }

    thread_local! {
        /// Operations and calls per kind: one cell each, so a kernel's add touches two words.
        static FLOPS: [Cell<f64>; 7] = const { [const { Cell::new(0.0) }; 7] };
        static CALLS: [Cell<u64>; 7] = const { [const { Cell::new(0) }; 7] };
    }

    /// Adds `flops` operations (one call) of kind `kind` to this thread's counts.
    #[inline]
    pub fn add(kind: Kernel, flops: f64) {
        let k = kind as usize;
        FLOPS.with(|f| f[k].set(f[k].get() + flops));
        CALLS.with(|c| c[k].set(c[k].get() + 1));
    }

    /// This thread's counts since the last call, which resets them.
    pub fn take() -> Counts {
        Counts {
            flops: FLOPS.with(|f| std::array::from_fn(|k| f[k].replace(0.0))),
            calls: CALLS.with(|c| std::array::from_fn(|k| c[k].replace(0))),
        }
    }

    /// A Cholesky factorisation of side n (dpotrf's count).
    pub fn cholesky(n: usize) -> f64 {
        let n = n as f64;
        n * n * n / 3.0 + n * n / 2.0 + n / 6.0
    }

    /// The inverse of a matrix from its Cholesky factor, side n (dpotri's count).
    pub fn inverse_cholesky(n: usize) -> f64 {
        let n = n as f64;
        2.0 * n * n * n / 3.0 + n * n / 2.0 + n / 6.0
    }

    /// A product of an m x k matrix by a k x p one.
    pub fn product(m: usize, k: usize, p: usize) -> f64 {
        2.0 * m as f64 * k as f64 * p as f64
    }
}

/// A public kernel that runs its generic body `$body::<multiply-add, lanes>` as the widest
/// build the CPU has ([`build`]): AVX-512 (vectors of eight), AVX2 (four), else portable (two).
/// Each call first adds its floating-point operations, `$flops` from its arguments, to
/// [`flops`] under the kernel kind `$kind`.
macro_rules! dispatched {
    ($(#[$doc:meta])* pub fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $body:ident, $kind:ident: $flops:expr;) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            flops::add(flops::Kernel::$kind, $flops);
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
                fn build512($($arg: $ty),*) $(-> $ret)? {
                    $body::<Fused, 8>($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn build256($($arg: $ty),*) $(-> $ret)? {
                    $body::<Fused, 4>($($arg),*)
                }
                match build() {
                    // SAFETY: `build` checked that this CPU has AVX-512 (F, VL, DQ), AVX2 and FMA.
                    Build::Avx512 => return unsafe { build512($($arg),*) },
                    // SAFETY: `build` checked that this CPU has AVX2 and FMA.
                    Build::Avx2 => return unsafe { build256($($arg),*) },
                    Build::Portable => {}
                }
            }
            $body::<Plain, 2>($($arg),*)
        }
    };
}

/// Dot product of two equally long slices (four accumulators; portable, for the short loops
/// of the callers).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    flops::add(flops::Kernel::Vector, 2.0 * a.len().min(b.len()) as f64);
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
    flops::add(flops::Kernel::Vector, 2.0 * x.len().min(y.len()) as f64);
    axpy_in::<Plain>(alpha, x, y)
}

#[inline(always)]
fn axpy_in<A: MulAdd>(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = A::mul_add(alpha, *xi, *yi);
    }
}

dispatched! {
    /// In-place Cholesky factorisation of the n x n symmetric matrix in `a` (its lower triangle
    /// is read): afterwards the lower triangle holds L with a = L L'. The strict upper triangle
    /// is scratch afterwards. False if a pivot is not positive (the matrix is not positive
    /// definite, or not finite).
    ///
    /// Blocked by panels of 32 columns: a panel is factorised by sub-panels of four
    /// (left-looking within each), then the trailing lower triangle takes the panel's rank-32
    /// update by register tiles of four columns (`tile`), which read and write each trailing
    /// entry once per panel.
    pub fn cholesky(a: &mut [f64], n: usize) -> bool = cholesky_in, Cholesky: flops::cholesky(n);
}

#[inline(always)]
fn cholesky_in<A: MulAdd, const V: usize>(a: &mut [f64], n: usize) -> bool {
    const PANEL: usize = 32;
    debug_assert!(a.len() >= n * n);
    let mut kb = 0;
    while kb < n {
        let w = (n - kb).min(PANEL);
        // The panel by sub-panels of four: each takes the update of the panel's earlier
        // columns by tiles, then is factorised left-looking within itself.
        let mut sb = kb;
        while sb < kb + w {
            let sw = (kb + w - sb).min(4);
            update_columns::<A, V>(a, n, kb..sb, (sb, sb + sw));
            for k in sb..sb + sw {
                for q in sb..k {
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
            sb += sw;
        }
        update_columns::<A, V>(a, n, kb..kb + w, (kb + w, n));
        kb += w;
    }
    true
}

/// The update of the lower triangle's columns `from..to` (rows from each one's diagonal down)
/// by the factorised columns `panel`: a_ij -= sum_q L_iq L_jq. Four columns at a time by
/// register tiles from their diagonal down (the six entries of the tile's 4 x 4 diagonal block
/// above its diagonal are updated too: scratch); the last columns one at a time.
#[inline(always)]
fn update_columns<A: MulAdd, const V: usize>(
    a: &mut [f64],
    n: usize,
    panel: std::ops::Range<usize>,
    (from, to): (usize, usize),
) {
    if panel.is_empty() {
        return;
    }
    let (done, rest) = a.split_at_mut(from * n);
    let to4 = from + (to - from) / 4 * 4;
    for j0 in (from..to4).step_by(4) {
        let jc = (j0 - from) * n;
        tile_rows::<A, V>(
            done,
            n,
            (j0, n),
            &|_| panel.clone(),
            &|q: usize| std::array::from_fn(|qq| done[j0 + qq + q * n]),
            &mut Out {
                c: rest,
                offset: jc,
                ldc: n,
                subtract: true,
            },
        );
    }
    for j in to4..to {
        let y = &mut rest[(j - from) * n + j..(j - from) * n + n];
        for q in panel.clone() {
            axpy_in::<A>(-done[j + q * n], &done[q * n + j..q * n + n], y);
        }
    }
}

/// Solves L y = b in place (b becomes y), L the lower triangle of `l` (n x n): four rows at a
/// time, the rows below them updated by their four columns in one pass.
#[inline(always)]
fn solve_lower_in<A: MulAdd>(l: &[f64], n: usize, b: &mut [f64]) {
    let mut j = 0;
    while j + 4 <= n {
        for jj in j..j + 4 {
            let yj = b[jj] / l[jj + jj * n];
            b[jj] = yj;
            for i in jj + 1..j + 4 {
                b[i] = A::mul_add(-l[i + jj * n], yj, b[i]);
            }
        }
        let y: [f64; 4] = std::array::from_fn(|q| -b[j + q]);
        let cols: [&[f64]; 4] = std::array::from_fn(|q| &l[(j + q) * n + j + 4..(j + q + 1) * n]);
        for (i, bi) in b[j + 4..n].iter_mut().enumerate() {
            let mut s = *bi;
            for q in 0..4 {
                s = A::mul_add(cols[q][i], y[q], s);
            }
            *bi = s;
        }
        j += 4;
    }
    for j in j..n {
        let yj = b[j] / l[j + j * n];
        b[j] = yj;
        axpy_in::<A>(-yj, &l[j * n + j + 1..j * n + n], &mut b[j + 1..n]);
    }
}

/// Solves L' x = y in place (y becomes x), L the lower triangle of `l` (n x n): the last rows
/// one by one, then four rows at a time, whose four dot products with the solved rows below
/// take one pass.
#[inline(always)]
fn solve_lower_transposed_in<A: MulAdd, const V: usize>(l: &[f64], n: usize, b: &mut [f64]) {
    let n4 = n - n % 4;
    for j in (n4..n).rev() {
        let s = dot_in::<A>(&l[j * n + j + 1..j * n + n], &b[j + 1..n]);
        b[j] = (b[j] - s) / l[j + j * n];
    }
    for j in (0..n4).step_by(4).rev() {
        let below = &b[j + 4..n];
        let cols: [&[f64]; 4] = std::array::from_fn(|q| &l[(j + q) * n + j + 4..(j + q + 1) * n]);
        let mut acc = [[0.0f64; V]; 4];
        let (head, tail) = below.as_chunks::<V>();
        for (c, x) in head.iter().enumerate() {
            for q in 0..4 {
                let lq = &cols[q][c * V..c * V + V];
                for r in 0..V {
                    acc[q][r] = A::mul_add(lq[r], x[r], acc[q][r]);
                }
            }
        }
        let mut s: [f64; 4] = std::array::from_fn(|q| acc[q].iter().sum());
        let t0 = head.len() * V;
        for (i, x) in tail.iter().enumerate() {
            for q in 0..4 {
                s[q] = A::mul_add(cols[q][t0 + i], *x, s[q]);
            }
        }
        for jj in (j..j + 4).rev() {
            let mut r = b[jj] - s[jj - j];
            for i in jj + 1..j + 4 {
                r = A::mul_add(-l[i + jj * n], b[i], r);
            }
            b[jj] = r / l[jj + jj * n];
        }
    }
}

dispatched! {
    /// Solves (L L') x = b in place.
    pub fn solve_cholesky(l: &[f64], n: usize, b: &mut [f64]) = solve_cholesky_in, Solve: 2.0 * (n * n) as f64;
}

#[inline(always)]
fn solve_cholesky_in<A: MulAdd, const V: usize>(l: &[f64], n: usize, b: &mut [f64]) {
    solve_lower_in::<A>(l, n, b);
    solve_lower_transposed_in::<A, V>(l, n, b);
}

/// log det(L L') = 2 sum log L_ii.
pub fn logdet_cholesky(l: &[f64], n: usize) -> f64 {
    2.0 * (0..n).map(|i| l[i + i * n].ln()).sum::<f64>()
}

dispatched! {
    /// The inverse (L L')^{-1} into `out` (n x n, both triangles filled), through U = L^{-T} in
    /// `tmp` (n x n scratch).
    ///
    /// Column i of U is row i of L^{-1}: U e_i = (e_i - sum_{k<i} L_ik U e_k) / L_ii, four
    /// columns at a time (the finished columns' part by register tiles); then (L L')^{-1} = U U', its upper triangle by register
    /// tiles (`tile`) over the columns where both rows of U can be nonzero, mirrored.
    pub fn inverse_cholesky(l: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) = inverse_cholesky_in, Inverse: flops::inverse_cholesky(n);
}

#[inline(always)]
fn inverse_cholesky_in<A: MulAdd, const V: usize>(
    l: &[f64],
    n: usize,
    tmp: &mut [f64],
    out: &mut [f64],
) {
    let n4 = n - n % 4;
    // Four columns of U at a time: first what the finished columns give them, by register
    // tiles of rows r0.. over the columns k >= r0 (U[r, k] is zero for k < r), then within the
    // four, column by column.
    for i0 in (0..n4).step_by(4) {
        let (done, rest) = tmp.split_at_mut(i0 * n);
        let cols = &mut rest[..4 * n];
        cols.fill(0.0);
        // A tile from row r sums over k >= r; its rows past i0 add zeros (U[r, k] = 0, k < r).
        tile_rows::<A, V>(
            done,
            n,
            (0, i0),
            &|r: usize| r..i0,
            &|k: usize| std::array::from_fn(|q| l[i0 + q + k * n]),
            &mut Out {
                c: cols,
                offset: 0,
                ldc: n,
                subtract: true,
            },
        );
        for q in 0..4 {
            let i = i0 + q;
            let (before, this) = cols.split_at_mut(q * n);
            let col = &mut this[..n];
            col[i] = 1.0;
            for qq in 0..q {
                let k = i0 + qq;
                axpy_in::<A>(
                    -l[i + k * n],
                    &before[qq * n..qq * n + k + 1],
                    &mut col[..k + 1],
                );
            }
            let inv = 1.0 / l[i + i * n];
            for x in &mut col[..=i] {
                *x *= inv;
            }
        }
    }
    for i in n4..n {
        let (done, rest) = tmp.split_at_mut(i * n);
        let col = &mut rest[..n];
        col.fill(0.0);
        col[i] = 1.0;
        // U[:, k] is zero below row k: column k contributes to rows 0..=k only.
        for k in 0..i {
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
    for jb in (0..n4).step_by(4) {
        // Rows up to the tile's last column; U[:, c] is zero below row c, so the sum runs
        // over c >= jb.
        tile_rows::<A, V>(
            u,
            n,
            (0, jb + 4),
            &|_| jb..n,
            &|c: usize| std::array::from_fn(|q| u[c * n + jb + q]),
            &mut Out {
                c: out,
                offset: jb * n,
                ldc: n,
                subtract: false,
            },
        );
    }
    for j in n4..n {
        for i in 0..=j {
            out[i + j * n] = (j..n).fold(0.0, |s, c| A::mul_add(u[i + c * n], u[j + c * n], s));
        }
    }
    mirror_upper(out, n);
}

dispatched! {
    /// y = A x for A of `rows` x `cols` (column-major).
    pub fn gemv(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) = gemv_in, Gemv: 2.0 * (rows * cols) as f64;
}

#[inline(always)]
fn gemv_in<A: MulAdd, const V: usize>(
    a: &[f64],
    rows: usize,
    cols: usize,
    x: &[f64],
    y: &mut [f64],
) {
    y[..rows].fill(0.0);
    for (j, &xj) in x.iter().enumerate().take(cols) {
        if xj != 0.0 {
            axpy_in::<A>(xj, &a[j * rows..(j + 1) * rows], &mut y[..rows]);
        }
    }
}

/// y = A' x for A of `rows` x `cols` (column-major).
pub fn gemv_t(a: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    flops::add(flops::Kernel::Gemv, 2.0 * (rows * cols) as f64);
    for (j, yj) in y.iter_mut().enumerate().take(cols) {
        *yj = dot_in::<Plain>(&a[j * rows..(j + 1) * rows], &x[..rows]);
    }
}

/// One tile of a product: rows i..i + H V of A (column-major, `lda` rows) times the four
/// columns that `bcol(l)` gives for each inner index l in `ls`, accumulated in H x 4 vectors of
/// V lanes that stay in registers (H loads of A and four of B per 4 H V multiply-adds).
#[inline(always)]
fn tile<A: MulAdd, const V: usize, const H: usize>(
    a: &[f64],
    lda: usize,
    i: usize,
    ls: std::ops::Range<usize>,
    bcol: &impl Fn(usize) -> [f64; 4],
) -> [[[f64; V]; H]; 4] {
    let mut acc = [[[0.0f64; V]; H]; 4];
    for l in ls {
        let col = &a[l * lda + i..l * lda + i + H * V];
        let bl = bcol(l);
        for h in 0..H {
            let al = &col[h * V..h * V + V];
            for (q, accq) in acc.iter_mut().enumerate() {
                for r in 0..V {
                    accq[h][r] = A::mul_add(al[r], bl[q], accq[h][r]);
                }
            }
        }
    }
    acc
}

/// Where [`tile_rows`] puts its four columns: element (i, q) at `c[offset + i + q * ldc]`,
/// stored (`subtract` false) or subtracted from what is there.
struct Out<'a> {
    c: &'a mut [f64],
    offset: usize,
    ldc: usize,
    subtract: bool,
}

impl Out<'_> {
    #[inline(always)]
    fn put(&mut self, i: usize, q: usize, x: &[f64]) {
        let at = self.offset + i + q * self.ldc;
        let dst = &mut self.c[at..at + x.len()];
        if self.subtract {
            for (d, x) in dst.iter_mut().zip(x) {
                *d -= x;
            }
        } else {
            dst.copy_from_slice(x);
        }
    }
}

/// Tiles of H vectors of V lanes from row `from` while one starts before `to` and ends within
/// the m rows ([`tile_rows`]); returns the row after the last.
#[inline(always)]
fn tiles_of<A: MulAdd, const V: usize, const H: usize>(
    a: &[f64],
    m: usize,
    (from, to): (usize, usize),
    ls: &impl Fn(usize) -> std::ops::Range<usize>,
    bcol: &impl Fn(usize) -> [f64; 4],
    out: &mut Out,
) -> usize {
    let mut i = from;
    while i < to && i + H * V <= m {
        let acc = tile::<A, V, H>(a, m, i, ls(i), bcol);
        for (q, accq) in acc.iter().enumerate() {
            for (h, v) in accq.iter().enumerate() {
                out.put(i + h * V, q, v);
            }
        }
        i += H * V;
    }
    i
}

/// Rows `from..to` of four columns of C = A B (A of `m` rows, column-major; the four columns of
/// B given by `bcol`; a tile from row i sums over `ls(i)`) into `out`: tiles of four vectors
/// (vectors of eight only), two or one while they fit in the m rows, then narrower vectors, the
/// last rows one by one. A tile may run past `to` (never past m): the caller's rows there must
/// take what the tile computes (rows of zeros of A, or scratch).
#[inline(always)]
fn tile_rows<A: MulAdd, const V: usize>(
    a: &[f64],
    m: usize,
    (from, to): (usize, usize),
    ls: &impl Fn(usize) -> std::ops::Range<usize>,
    bcol: &impl Fn(usize) -> [f64; 4],
    out: &mut Out,
) {
    let mut i = from;
    // Vectors of eight have 32 registers: four vectors a tile there (16 accumulators).
    if V >= 8 {
        i = tiles_of::<A, V, 4>(a, m, (i, to), ls, bcol, out);
    }
    i = tiles_of::<A, V, 2>(a, m, (i, to), ls, bcol, out);
    i = tiles_of::<A, V, 1>(a, m, (i, to), ls, bcol, out);
    // Narrower tails (vectors of four, then two): each fits at most once here.
    if V > 4 {
        i = tiles_of::<A, 4, 1>(a, m, (i, to), ls, bcol, out);
    }
    if V > 2 {
        i = tiles_of::<A, 2, 1>(a, m, (i, to), ls, bcol, out);
    }
    for i in i..to {
        let mut acc = [0.0f64; 4];
        for l in ls(i) {
            let bl = bcol(l);
            for q in 0..4 {
                acc[q] = A::mul_add(a[i + l * m], bl[q], acc[q]);
            }
        }
        for (q, x) in acc.iter().enumerate() {
            out.put(i, q, std::slice::from_ref(x));
        }
    }
}

/// C = A B (A m x k, B k x p, C m x p, column-major) by tiles of four columns; with `upper`
/// only the tiles that reach the upper triangle (rows up to the tile's last column), the rest
/// of C left for the caller to mirror.
#[inline(always)]
fn gemm_tiles<A: MulAdd, const V: usize>(
    a: &[f64],
    m: usize,
    k: usize,
    b: &[f64],
    p: usize,
    c: &mut [f64],
    upper: bool,
) {
    let p4 = p - p % 4;
    for j in (0..p4).step_by(4) {
        let bcol = |l: usize| std::array::from_fn(|q| b[l + (j + q) * k]);
        let to = if upper { m.min(j + 4) } else { m };
        tile_rows::<A, V>(
            a,
            m,
            (0, to),
            &|_| 0..k,
            &bcol,
            &mut Out {
                c,
                offset: j * m,
                ldc: m,
                subtract: false,
            },
        );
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
    /// C = A B for A (m x k), B (k x p), C (m x p), all column-major. Tiles of two (or four)
    /// vectors by four columns of C are accumulated in registers over the whole inner dimension
    /// (`tile`); the rows and columns beyond the tiles one by one.
    pub fn gemm(a: &[f64], m: usize, k: usize, b: &[f64], p: usize, c: &mut [f64]) = gemm_in, Gemm: 2.0 * (m * k) as f64 * p as f64;
}

#[inline(always)]
fn gemm_in<A: MulAdd, const V: usize>(
    a: &[f64],
    m: usize,
    k: usize,
    b: &[f64],
    p: usize,
    c: &mut [f64],
) {
    gemm_tiles::<A, V>(a, m, k, b, p, c, false);
}

dispatched! {
    /// C = A B for A (m x k) and B (k x m) where A B is known to be symmetric (A = X', B = S X
    /// with S symmetric): the tiles that reach the upper triangle, then the lower triangle
    /// mirrored from the upper (about half the work of [`gemm`]).
    pub fn gemm_symmetric(a: &[f64], m: usize, k: usize, b: &[f64], c: &mut [f64]) = gemm_symmetric_in, Gemm: (m * (m + 1)) as f64 * k as f64;
}

#[inline(always)]
fn gemm_symmetric_in<A: MulAdd, const V: usize>(
    a: &[f64],
    m: usize,
    k: usize,
    b: &[f64],
    c: &mut [f64],
) {
    gemm_tiles::<A, V>(a, m, k, b, m, c, true);
    mirror_upper(c, m);
}

/// The strict lower triangle of the n x n matrix `c` from its upper triangle.
fn mirror_upper(c: &mut [f64], n: usize) {
    for j in 0..n {
        for i in j + 1..n {
            c[i + j * n] = c[j + i * n];
        }
    }
}

/// The transpose of the `rows` x `cols` column-major matrix `a` (cols x rows, column-major).
pub fn transpose(a: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    let mut t = vec![0.0; rows * cols];
    for j in 0..cols {
        for i in 0..rows {
            t[j + i * cols] = a[i + j * rows];
        }
    }
    t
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
        let mut lcg = stack_prng::Lcg::new(seed);
        let mut rnd = || lcg.unit() - 0.5;
        let a = DMatrix::from_fn(n, n, |_, _| rnd());
        &a * a.transpose() + DMatrix::identity(n, n) * 0.1
    }

    /// Against nalgebra's own factorisation, inverse and solves (an independent implementation),
    /// both builds: portable and fused (the fused one runs here as `f64::mul_add` calls where the
    /// CPU lacks FMA, so both are checked on any machine), and the public dispatch.
    #[test]
    fn kernels_match_nalgebra() {
        // Every vector width with both multiply-adds (the widths are plain Rust arrays, so
        // each runs on any CPU).
        check::<Plain, 2>();
        check::<Plain, 4>();
        check::<Plain, 8>();
        check::<Fused, 2>();
        check::<Fused, 4>();
        check::<Fused, 8>();
        let a = spd(17, 3);
        let mut l = from_nalgebra(&a);
        assert!(cholesky(&mut l, 17));
        let mut p = from_nalgebra(&a);
        assert!(cholesky_in::<Plain, 2>(&mut p, 17));
        // The lower triangles (the strict upper one is scratch).
        let d = (0..17)
            .flat_map(|j| (j..17).map(move |i| i + j * 17))
            .map(|at| (l[at] - p[at]).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-12, "dispatched vs portable: {d}");
    }

    fn check<A: MulAdd, const V: usize>() {
        for n in [1usize, 2, 3, 4, 5, 7, 8, 9, 13, 16, 17, 23, 40, 81] {
            let a = spd(n, n as u64);
            let mut l = from_nalgebra(&a);
            assert!(cholesky_in::<A, V>(&mut l, n));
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
            solve_cholesky_in::<A, V>(&l, n, &mut x);
            let xw = want.solve(&b);
            let err = (DVector::from_vec(x) - &xw).amax();
            assert!(
                err <= 1e-9 * xw.amax().max(1.0),
                "n {n}: solve error {err} of {}",
                xw.amax()
            );
            let (mut tmp, mut inv) = (vec![0.0; n * n], vec![0.0; n * n]);
            inverse_cholesky_in::<A, V>(&l, n, &mut tmp, &mut inv);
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
            let c = spd(n, 99).columns(0, n.min(41)).into_owned();
            let p = c.ncols();
            let mut out = vec![0.0; n * p];
            gemm_in::<A, V>(a.as_slice(), n, n, c.as_slice(), p, &mut out);
            assert!((DMatrix::from_column_slice(n, p, &out) - &a * &c).amax() < 1e-12);
            // A wide times a square one (m < k).
            let mut out = vec![0.0; p * n];
            let ct = c.transpose();
            gemm_in::<A, V>(ct.as_slice(), p, n, a.as_slice(), n, &mut out);
            assert!((DMatrix::from_column_slice(p, n, &out) - &ct * &a).amax() < 1e-12);
            // C' A C with A symmetric, from C' and A C.
            let ac = &a * &c;
            let mut out = vec![0.0; p * p];
            let ct = transpose(c.as_slice(), n, p);
            assert_eq!(DMatrix::from_column_slice(p, n, &ct), c.transpose());
            gemm_symmetric_in::<A, V>(&ct, p, n, ac.as_slice(), &mut out);
            let want = c.transpose() * &ac;
            assert!(
                (DMatrix::from_column_slice(p, p, &out) - &want).amax()
                    < 1e-12 * want.amax().max(1.0)
            );
            // X' S X with more columns than rows in X (m > k: a rank-deficient product).
            let x = DMatrix::from_fn(n, n + 5, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
            let sx = &a * &x;
            let mut out = vec![0.0; (n + 5) * (n + 5)];
            gemm_symmetric_in::<A, V>(
                &transpose(x.as_slice(), n, n + 5),
                n + 5,
                n,
                sx.as_slice(),
                &mut out,
            );
            let want = x.transpose() * &sx;
            assert!(
                (DMatrix::from_column_slice(n + 5, n + 5, &out) - &want).amax()
                    < 1e-12 * want.amax().max(1.0)
            );
            let mut y = vec![0.0; n];
            gemv_in::<A, V>(a.as_slice(), n, n, b.as_slice(), &mut y);
            assert!((DVector::from_vec(y.clone()) - &a * &b).amax() < 1e-12);
            gemv_t(a.as_slice(), n, n, b.as_slice(), &mut y);
            assert!((DVector::from_vec(y) - a.transpose() * &b).amax() < 1e-12);
        }
    }

    /// The public kernels in every build this CPU runs (AVX-512, AVX2, portable, through
    /// [`cap`]), against nalgebra. Other tests running meanwhile may take a narrower build for a
    /// while: their results differ in the last bits only.
    #[test]
    fn every_build_this_cpu_runs_matches_nalgebra() {
        let best = detected();
        for b in [Build::Avx512, Build::Avx2, Build::Portable] {
            if b > best {
                eprintln!(
                    "dense: this CPU has no {} build, not checked here",
                    b.name()
                );
                continue;
            }
            cap(b);
            assert_eq!(build(), b);
            eprintln!("dense: checking the {} build", b.name());
            for n in [7usize, 40, 81] {
                let a = spd(n, 5 + n as u64);
                let mut l = from_nalgebra(&a);
                assert!(cholesky(&mut l, n), "{}", b.name());
                let want = a.clone().cholesky().unwrap();
                let (mut tmp, mut inv) = (vec![0.0; n * n], vec![0.0; n * n]);
                inverse_cholesky(&l, n, &mut tmp, &mut inv);
                let iw = want.inverse();
                let err = (DMatrix::from_column_slice(n, n, &inv) - &iw).amax();
                assert!(err <= 1e-9 * iw.amax(), "{} n {n}: inverse {err}", b.name());
                let rhs = DVector::from_fn(n, |i, _| (i as f64).cos());
                let mut x = rhs.as_slice().to_vec();
                solve_cholesky(&l, n, &mut x);
                let err = (DVector::from_vec(x) - want.solve(&rhs)).amax();
                assert!(err <= 1e-9 * iw.amax(), "{} n {n}: solve {err}", b.name());
                let c = spd(n, 77).columns(0, n.min(21)).into_owned();
                let p = c.ncols();
                let mut out = vec![0.0; n * p];
                gemm(a.as_slice(), n, n, c.as_slice(), p, &mut out);
                assert!((DMatrix::from_column_slice(n, p, &out) - &a * &c).amax() < 1e-11);
                let ac = &a * &c;
                let mut sym = vec![0.0; p * p];
                gemm_symmetric(
                    &transpose(c.as_slice(), n, p),
                    p,
                    n,
                    ac.as_slice(),
                    &mut sym,
                );
                let sw = c.transpose() * &ac;
                assert!((DMatrix::from_column_slice(p, p, &sym) - &sw).amax() < 1e-11 * sw.amax());
            }
        }
        cap(Build::Avx512);
        assert_eq!(build(), best);
    }

    /// Negative control: an indefinite or non-finite matrix is refused.
    #[test]
    fn cholesky_refuses_indefinite_and_nan() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut a, 2));
        let mut a = vec![1.0, 0.0, 0.0, f64::NAN];
        assert!(!cholesky(&mut a, 2));
    }

    /// Each kernel adds its count under its kind, once per call (gemv_t does not count its
    /// inner dots again), `take` resets, and another thread's work is not counted here.
    #[test]
    fn kernels_count_their_operations_per_thread() {
        flops::take();
        let (a, b) = (vec![1.0; 3 * 4], vec![1.0; 4 * 5]);
        let mut c = vec![0.0; 3 * 5];
        gemm(&a, 3, 4, &b, 5, &mut c);
        let mut l = spd(17, 3).as_slice().to_vec();
        assert!(cholesky(&mut l, 17));
        let mut y = vec![0.0; 4];
        gemv_t(&a, 3, 4, &[1.0; 3], &mut y);
        std::thread::spawn(|| {
            let mut c = vec![0.0; 9];
            gemm(&[1.0; 9], 3, 3, &[1.0; 9], 3, &mut c);
        })
        .join()
        .unwrap();
        let got = flops::take();
        let of = |k: flops::Kernel| (got.flops[k as usize], got.calls[k as usize]);
        assert_eq!(of(flops::Kernel::Gemm), (120.0, 1));
        // dpotrf at n = 17: 17^3 / 3 + 17^2 / 2 + 17 / 6 = 1785.
        let (chol, calls) = of(flops::Kernel::Cholesky);
        assert!(
            (chol - 1785.0).abs() < 1e-9 && calls == 1,
            "{chol} in {calls} calls"
        );
        assert_eq!(of(flops::Kernel::Gemv), (24.0, 1));
        assert_eq!(of(flops::Kernel::Vector), (0.0, 0));
        assert!((got.total() - (120.0 + 1785.0 + 24.0)).abs() < 1e-9);
        assert_eq!(flops::take().total(), 0.0);
    }
}
