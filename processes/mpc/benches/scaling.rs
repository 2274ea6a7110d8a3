//! How the MPC solvers' cost grows with the horizon N, and how far each is from what this core
//! can do: one run prints three tables.
//!
//! 1. The machine: one core's peak of fused multiply-adds (independent AVX-512 and AVX2 FMA
//!    chains, no memory traffic), its memory bandwidth (a triad over arrays far larger than the
//!    caches), and the rate this crate's own kernels (`dense::gemm`, `dense::cholesky`) reach on
//!    square matrices of side 8 to 256: the roof a solver built from them meets at its sizes.
//! 2. The solvers along the closed loop of the default scenario (`stack_mpc::trajectory`: cruise,
//!    the left evasion at 2.5 s), the steps solved in order: minimax-rt at N = 5, 10, 20, 40,
//!    minimax-exact's specialised barrier at N = 5, 10, 20 (its constructor refuses N = 40:
//!    `stack_config::MAX_EXACT_HORIZON`, the row says so) and the nominal QP (active set, warm)
//!    at N = 10, 20, 40, 80. Per row: the median and p99 of the solve time, the mean iterations, the
//!    floating-point operations per solve as counted by the kernels and the solvers' own loops
//!    (`dense::flops`), the achieved rate and its share of the FMA peak, the kernel kind that
//!    does most of the operations, and the mean side of the Cholesky factorisations (from their
//!    count, `(3 flops / calls)^(1/3)`). The anchors in the same run: the nominal QP on
//!    Clarabel at every N, minimax-exact on Clarabel's PSD cone at N = 5 and 10 (N = 20, side 161, takes
//!    minutes per solve).
//! 3. The fitted exponent of time (and of operations) against N per solver (least squares on
//!    the logarithms over the Ns of table 2).
//!
//! With `STACK_REFERENCE_PYTHON` set to a Python that has `tools/reference/requirements.txt`,
//! the run ends with `tools/reference/time_anchors.py` (cvxpy with Clarabel and CVXOPT on the
//! same minimax problems at N = 10 and 20) on the same machine.
//!
//! Run: `cargo bench -p stack-mpc --bench scaling` (about three minutes, most of it minimax-exact
//! at N = 20); under `cargo test` it runs a few steps at N <= 10 and a short peak, as a check
//! that it works. `-- minimax-rt` (any text) keeps only the solver rows whose name contains
//! it.

use stack_config::Controller;
use stack_mpc::Solution;
use stack_mpc::dense::{self, flops};
use stack_mpc::planner::ControllerImpl;
use stack_mpc::trajectory::{Step, closed_loop};
use std::hint::black_box;
use std::time::Instant;

/// One solver row: times, iterations and operation counts over its steps.
struct Row {
    steps: usize,
    median: f64,
    p99: f64,
    iterations: f64,
    /// Mean operations per solve.
    flops: f64,
    counts: flops::Counts,
}

/// Solves every step in order; the first error ends the row (its step's index and the error).
fn measure(
    steps: &[Step],
    mut solve: impl FnMut(&Step) -> Result<Solution, stack_mpc::MpcError>,
) -> Result<Row, String> {
    let mut times = Vec::with_capacity(steps.len());
    let mut iterations = 0u64;
    flops::take();
    for (i, s) in steps.iter().enumerate() {
        let t = Instant::now();
        let sol = black_box(solve(s)).map_err(|e| format!("step {i}: {e}"))?;
        times.push(t.elapsed().as_secs_f64());
        iterations += sol.iterations as u64;
    }
    let counts = flops::take();
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((p * times.len() as f64).ceil() as usize).clamp(1, times.len()) - 1];
    Ok(Row {
        steps: steps.len(),
        median: q(0.5),
        p99: q(0.99),
        iterations: iterations as f64 / steps.len() as f64,
        flops: counts.total() / steps.len() as f64,
        counts,
    })
}

fn config(n: usize, c: Controller) -> stack_config::WheelchairConfig {
    let mut cfg = stack_config::default_wheelchair();
    cfg.mpc.horizon = n;
    cfg.mpc.controller = c;
    cfg
}

fn controller(n: usize, c: Controller) -> ControllerImpl {
    let cfg = config(n, c);
    ControllerImpl::new(&cfg.mpc, &cfg.model).expect("controller of the default chair")
}

/// `count` steps of the closed loop run by controller `c` at horizon `n`.
fn steps(n: usize, c: Controller, count: usize) -> Vec<Step> {
    closed_loop(&config(n, c), (0.12, 0.03), count)
        .expect("closed loop")
        .into_iter()
        .map(|(s, _)| s)
        .collect()
}

/// `take` steps spread evenly over `all`.
fn picks(all: &[Step], take: usize) -> Vec<Step> {
    let stride = (all.len() / take.max(1)).max(1);
    all.iter().step_by(stride).take(take).cloned().collect()
}

/// Best of `reps` runs of `f`, which returns (operations or bytes, seconds): the largest rate.
fn best_rate(reps: usize, mut f: impl FnMut() -> (f64, f64)) -> f64 {
    (0..reps)
        .map(|_| {
            let (work, s) = f();
            work / s
        })
        .fold(0.0, f64::max)
}

/// Fused multiply-adds on 16 independent accumulators of `lanes` doubles, `iters` rounds:
/// (operations, seconds). Each accumulator's chain is a x c + d with c < 1, so the values stay
/// finite, and the result is kept (black_box), so nothing is optimised away.
#[cfg(target_arch = "x86_64")]
fn fma_peak(build: dense::Build, iters: u64) -> Option<(f64, f64)> {
    use std::arch::x86_64::*;
    const CHAINS: usize = 16;
    #[target_feature(enable = "avx512f")]
    fn run512(iters: u64) -> f64 {
        let (c, d) = (_mm512_set1_pd(0.999_999), _mm512_set1_pd(1e-9));
        let mut acc = [_mm512_set1_pd(1.0); CHAINS];
        for _ in 0..iters {
            for a in acc.iter_mut() {
                *a = _mm512_fmadd_pd(*a, c, d);
            }
        }
        acc.iter().map(|a| _mm512_reduce_add_pd(*a)).sum()
    }
    #[target_feature(enable = "avx2,fma")]
    fn run256(iters: u64) -> f64 {
        let (c, d) = (_mm256_set1_pd(0.999_999), _mm256_set1_pd(1e-9));
        let mut acc = [_mm256_set1_pd(1.0); CHAINS];
        for _ in 0..iters {
            for a in acc.iter_mut() {
                *a = _mm256_fmadd_pd(*a, c, d);
            }
        }
        let mut out = [0.0; 4];
        let mut s = 0.0;
        for a in acc {
            // SAFETY: `out` holds four doubles.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), a) };
            s += out.iter().sum::<f64>();
        }
        s
    }
    let lanes = match build {
        dense::Build::Avx512 => 8,
        dense::Build::Avx2 => 4,
        dense::Build::Portable => return None,
    };
    if build > dense::detected() {
        return None;
    }
    let iters = black_box(iters);
    let t = Instant::now();
    // SAFETY: `dense::detected` found the features this build needs on this CPU.
    let sum = unsafe {
        if lanes == 8 {
            run512(iters)
        } else {
            run256(iters)
        }
    };
    black_box(sum);
    Some((
        2.0 * (lanes * CHAINS) as f64 * iters as f64,
        t.elapsed().as_secs_f64(),
    ))
}

#[cfg(not(target_arch = "x86_64"))]
fn fma_peak(_: dense::Build, _: u64) -> Option<(f64, f64)> {
    None
}

/// The triad a = b + s c over `n` doubles: (bytes read and written, seconds).
fn triad(a: &mut [f64], b: &[f64], c: &[f64]) -> (f64, f64) {
    let t = Instant::now();
    for ((x, y), z) in a.iter_mut().zip(b).zip(c) {
        *x = y + 0.5 * z;
    }
    black_box(&a);
    ((3 * 8 * a.len()) as f64, t.elapsed().as_secs_f64())
}

/// The rate of `dense::gemm` and `dense::cholesky` on side `n` (GFLOP/s): best of repeated runs
/// of at least `budget` seconds each.
fn kernels_at(n: usize, budget: f64) -> (f64, f64) {
    let mut lcg = stack_prng::Lcg::new(n as u64);
    let a: Vec<f64> = (0..n * n).map(|_| lcg.unit() - 0.5).collect();
    let mut c = vec![0.0; n * n];
    // A symmetric positive definite matrix: A A' + n I.
    let mut spd = vec![0.0; n * n];
    dense::gemm(&a, n, n, &dense::transpose(&a, n, n), n, &mut spd);
    for i in 0..n {
        spd[i + i * n] += n as f64;
    }
    let mut l = spd.clone();
    let timed = |f: &mut dyn FnMut(), work: f64| {
        best_rate(3, || {
            let t = Instant::now();
            let mut reps = 0u64;
            while t.elapsed().as_secs_f64() < budget || reps == 0 {
                f();
                reps += 1;
            }
            (work * reps as f64, t.elapsed().as_secs_f64())
        })
    };
    let gemm = timed(
        &mut || dense::gemm(&a, n, n, &a, n, black_box(&mut c)),
        flops::product(n, n, n),
    );
    let chol = timed(
        &mut || {
            l.copy_from_slice(&spd);
            assert!(dense::cholesky(black_box(&mut l), n));
        },
        flops::cholesky(n),
    );
    flops::take();
    (gemm / 1e9, chol / 1e9)
}

/// The least-squares slope of log y against log x.
fn exponent(points: &[(usize, f64)]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let xs: Vec<f64> = points.iter().map(|p| (p.0 as f64).ln()).collect();
    let ys: Vec<f64> = points.iter().map(|p| p.1.ln()).collect();
    let (mx, my) = (
        xs.iter().sum::<f64>() / xs.len() as f64,
        ys.iter().sum::<f64>() / ys.len() as f64,
    );
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    Some(sxy / sxx)
}

fn main() {
    // As every graph process does when it joins (`bench exact_memory` measures the difference).
    stack_shell::memory::keep_freed_memory();
    let quick = !std::env::args().any(|a| a == "--bench");
    let filter = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .unwrap_or_default();
    let wanted = |name: &str| name.contains(filter.as_str());

    // 1. The machine.
    println!("## The machine: one core\n");
    println!("| measure | rate |");
    println!("|---|---|");
    let iters = if quick { 20_000 } else { 20_000_000 };
    let mut peak = 0.0f64;
    for b in [dense::Build::Avx512, dense::Build::Avx2] {
        if let Some(r) = (fma_peak(b, iters).is_some())
            .then(|| best_rate(5, || fma_peak(b, iters).expect("checked")))
        {
            println!(
                "| FMA peak, {} (16 independent chains) | {:.1} GFLOP/s |",
                b.name(),
                r / 1e9
            );
            peak = peak.max(r);
        }
    }
    let n = if quick { 1 << 16 } else { 1 << 24 };
    let (mut a, b, c) = (vec![0.0; n], vec![1.0; n], vec![2.0; n]);
    let bw = best_rate(5, || triad(&mut a, &b, &c));
    println!(
        "| memory triad a = b + s c over 3 x {} MiB | {:.1} GB/s |",
        (n * 8) as f64 / (1 << 20) as f64,
        bw / 1e9
    );
    let sides: &[usize] = if quick {
        &[8, 32]
    } else {
        &[8, 16, 32, 64, 128, 256]
    };
    let budget = if quick { 0.001 } else { 0.2 };
    for &side in sides {
        let (g, ch) = kernels_at(side, budget);
        println!(
            "| dense::gemm / dense::cholesky at side {side} | {g:.2} / {ch:.2} GFLOP/s ({:.0} % / {:.0} % of peak) |",
            100.0 * g * 1e9 / peak.max(f64::MIN_POSITIVE),
            100.0 * ch * 1e9 / peak.max(f64::MIN_POSITIVE),
        );
    }
    println!("\nDense kernels built for: {}\n", dense::build().name());

    // 2. The solvers.
    println!("## The solvers along the closed loop\n");
    println!(
        "| solver | N | steps | median | p99 | mean iterations | flops / solve | GFLOP/s | % of peak | most flops in | mean Cholesky side |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    // Per solver: (N, median time) and (N, operations per solve).
    type Points = Vec<(usize, f64)>;
    let mut fits: Vec<(&str, Points, Points)> = Vec::new();
    let mut record = |name: &'static str, n: usize, r: Result<Row, String>| {
        let r = match r {
            Ok(r) => r,
            Err(e) => return println!("| {name} | {n} | failed: {e} | | | | | | | | |"),
        };
        let (kmax, fmax) = flops::KINDS
            .iter()
            .map(|&k| (k, r.counts.flops[k as usize]))
            .fold(
                (flops::Kernel::Other, -1.0),
                |m, x| if x.1 > m.1 { x } else { m },
            );
        let ci = flops::Kernel::Cholesky as usize;
        let side = if r.counts.calls[ci] > 0 {
            format!(
                "{:.0}",
                (3.0 * r.counts.flops[ci] / r.counts.calls[ci] as f64).cbrt()
            )
        } else {
            "-".into()
        };
        let rate = r.flops / r.median;
        println!(
            "| {name} | {n} | {} | {:.4} ms | {:.4} ms | {:.1} | {:.3e} | {:.2} | {:.1} | {} ({:.0} %) | {side} |",
            r.steps,
            r.median * 1e3,
            r.p99 * 1e3,
            r.iterations,
            r.flops,
            rate / 1e9,
            100.0 * rate / peak.max(f64::MIN_POSITIVE),
            kmax.name(),
            100.0 * fmax / r.counts.total().max(f64::MIN_POSITIVE),
        );
        match fits.iter_mut().find(|f| f.0 == name) {
            Some(f) => {
                f.1.push((n, r.median));
                f.2.push((n, r.flops));
            }
            None => fits.push((name, vec![(n, r.median)], vec![(n, r.flops)])),
        }
    };
    let anchor = |name: &str, n: usize, r: Result<Row, String>| {
        let r = match r {
            Ok(r) => r,
            Err(e) => return println!("| {name} (anchor) | {n} | failed: {e} | | | | | | | | |"),
        };
        println!(
            "| {name} (anchor) | {n} | | {:.4} ms | {:.4} ms | {:.1} | | | | | |",
            r.median * 1e3,
            r.p99 * 1e3,
            r.iterations
        );
    };
    let count = if quick { 3 } else { 200 };

    // The nominal QP: the active set, warm-started as in the loop, and Clarabel on the same QP.
    let nominal_ns: &[usize] = if quick { &[10] } else { &[10, 20, 40, 80] };
    if wanted("nominal QP") {
        for &n in nominal_ns {
            let seq = steps(n, Controller::Nominal, count);
            let ControllerImpl::Nominal(mut qp) = controller(n, Controller::Nominal) else {
                unreachable!()
            };
            let warm = measure(&seq, |s| qp.solve(&s.x0, &s.refs));
            record("nominal QP, active set warm", n, warm);
            let cl = measure(&seq, |s| qp.solve_clarabel(&s.x0, &s.refs));
            anchor("nominal QP, Clarabel", n, cl);
        }
    }
    let minimax_ns: &[usize] = if quick { &[5, 10] } else { &[5, 10, 20, 40] };
    for &n in minimax_ns {
        let want_rt = wanted("minimax-rt");
        let want_exact = wanted("minimax-exact");
        if !(want_rt || want_exact) {
            continue;
        }
        let seq = steps(n, Controller::MinimaxRt, count);
        if want_rt {
            let ControllerImpl::MinimaxRt(rt) = controller(n, Controller::MinimaxRt) else {
                unreachable!()
            };
            let r = measure(&seq, |s| rt.solve(&s.x0, &s.refs));
            record("minimax-rt, barrier Newton", n, r);
        }
        if want_exact {
            // minimax-exact on the minimax-rt loop's steps (the exact one's own loop at N = 20
            // would take minutes): every step up to N = 10, then 20 spread over them.
            let take = match (quick, n) {
                (true, 5) => 2,
                (true, _) => 0,
                (false, ..=10) => count,
                (false, _) => 20,
            };
            if take == 0 {
                continue;
            }
            let picked = picks(&seq, take);
            let cfg = config(n, Controller::MinimaxExact);
            let mut exact = match ControllerImpl::new(&cfg.mpc, &cfg.model) {
                Ok(ControllerImpl::MinimaxExact(e)) => e,
                Ok(_) => unreachable!(),
                Err(e) => {
                    println!(
                        "| minimax-exact, specialised barrier | {n} | refused: {e} | | | | | | | | |"
                    );
                    continue;
                }
            };
            let r = measure(&picked, |s| exact.solve_barrier(&s.x0, &s.refs));
            record("minimax-exact, specialised barrier", n, r);
            if n <= 10 && !quick {
                let few = picks(&seq, if n == 5 { 20 } else { 3 });
                let cl = measure(&few, |s| exact.solve_clarabel(&s.x0, &s.refs));
                anchor(
                    &format!("minimax-exact, Clarabel PSD {0} x {0}", 8 * n + 1),
                    n,
                    cl,
                );
            }
        }
    }

    // 3. The exponents.
    println!("\n## How the cost grows: time ~ N^k\n");
    println!("| solver | Ns | k of the median time | k of the operations |");
    println!("|---|---|---|---|");
    for (name, time, ops) in &fits {
        let ns: Vec<String> = time.iter().map(|p| p.0.to_string()).collect();
        let show = |k: Option<f64>| k.map_or("-".into(), |k| format!("{k:.2}"));
        println!(
            "| {name} | {} | {} | {} |",
            ns.join(", "),
            show(exponent(time)),
            show(exponent(ops))
        );
    }

    if let Some(python) = std::env::var_os("STACK_REFERENCE_PYTHON") {
        println!("\n## The Python anchors on the same machine (tools/reference/time_anchors.py)\n");
        let script = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tools/reference/time_anchors.py"
        );
        let mut cmd = std::process::Command::new(&python);
        cmd.arg(script);
        if quick {
            cmd.arg("--quick");
        } else {
            cmd.args(["--reps", "3"]);
        }
        match cmd.status() {
            Ok(s) if s.success() => {}
            Ok(s) => println!("time_anchors.py ended with {s}"),
            Err(e) => println!("cannot run {}: {e}", python.to_string_lossy()),
        }
    }
}
