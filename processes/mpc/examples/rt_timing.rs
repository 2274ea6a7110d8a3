//! Quick look at minimax-rt solve times (the criterion bench is the reference measurement).
use nalgebra::DMatrix;
use stack_model::linear::wheelchair_zoh;
use stack_model::wheelchair::Params;
use stack_mpc::minimax::rt::{MinimaxRt, Settings};

fn main() {
    let cfg = stack_config::default_wheelchair();
    let m = wheelchair_zoh(&Params::from(&cfg.model), 0.1);
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![125.0, 15.0]));
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.55, 0.15]));
    let pw = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![
        1e4,
        1.0 / 0.03f64.powi(2),
    ]));
    let pe = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![2500.0, 2500.0]));
    for n in [5, 10, 20] {
        let c = MinimaxRt::new(&m.a, &m.b, &q, &r, n, &pw, &pe, 30.0, Settings::default()).unwrap();
        let refs = vec![vec![1.0, 0.3]; n];
        let mut times = vec![];
        let mut it = 0;
        for _ in 0..20 {
            let s = c.solve(&[0.5, 0.0], &refs).unwrap();
            times.push(s.solve_time_s * 1e3);
            it = s.iterations;
        }
        times.sort_by(f64::total_cmp);
        println!(
            "N={n}: median {:.2} ms, max {:.2} ms, newton {it}",
            times[10], times[19]
        );
    }
}
