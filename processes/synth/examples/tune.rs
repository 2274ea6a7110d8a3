use stack_model::arm::ArmParams;
use stack_synth::closed_loop::*;
use stack_synth::lqg::*;
use stack_synth::lti::*;
use stack_synth::model::*;
use stack_synth::predictive::*;

fn step_info(g: &Ss) -> String {
    let r = [0.1, -0.15];
    let mut x = nalgebra::DVector::zeros(g.order());
    let rv = nalgebra::DVector::from_column_slice(&r);
    let mut ys = vec![];
    for _ in 0..1000 {
        let y = &g.c * &x + &g.d * &rv;
        ys.push([y[0] / r[0], y[1] / r[1]]);
        x = &g.a * &x + &g.b * &rv;
    }
    (0..2)
        .map(|c| {
            let peak = ys.iter().map(|y| y[c]).fold(f64::MIN, f64::max);
            let t10 = ys.iter().position(|y| y[c] >= 0.1).unwrap_or(1000) as f64 * g.dt;
            let t90 = ys.iter().position(|y| y[c] >= 0.9).unwrap_or(1000) as f64 * g.dt;
            let under = ys.iter().map(|y| y[c]).fold(f64::MAX, f64::min);
            format!(
                "os {:.3} rise {:.3} under {:.3}",
                peak - 1.0,
                t90 - t10,
                under
            )
        })
        .collect::<Vec<_>>()
        .join(" | ")
}

fn main() {
    let lin = Linearized::new(&ArmParams::ASSUMED, [0.0, 0.0], 0.005).unwrap();
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (kind, s0, s1, qi0, qi1) = (args[0], args[1], args[2], args[3], args[4]);
    if kind == 0.0 {
        let lw = LqgWeights {
            q: vec![1., 1., 1., 1., 20., 80., 50., 80., qi0, qi1],
            r: vec![1e-7 * s0, 1e-9 * s1],
            v_alpha: 1e5,
            v_eps: 1e-8,
            w: vec![1e-6, 1e-6, 0.1, 0.1],
        };
        let c = Lqg::design(&lin, &lw).unwrap().controller(&lin);
        let g = closed_loop(&lin, &c, Transfer::Yr);
        println!(
            "lqg R*({s0},{s1}) qi ({qi0},{qi1}) rho {:.4}: {}",
            g.spectral_radius(),
            step_info(&g)
        );
    } else {
        let mw = MpcWeights {
            n1: 8,
            n2: 58,
            nu: 14,
            q: vec![1., 1., 1., 1., 80., 30., qi0, qi1],
            r: vec![1e-7 * s0, 1e-8 * s1],
            v_alpha: 1e5,
            v_eps: 1e-8,
            v_input: 1e4,
            w: vec![1e-6, 1e-6, 0.1, 0.1],
            reference_time_constant_s: std::env::var("TAU")
                .map(|v| v.parse().unwrap())
                .unwrap_or(0.0),
        };
        let m = Mpc::design(&lin, &mw).unwrap();
        let c = m.controller(&lin, None);
        let g = closed_loop(&lin, &c, Transfer::Yr);
        let wu = Weight { a: 0.95, k: 0.05 };
        let h = hinf_norm(&weighted(&wu, &closed_loop(&lin, &c, Transfer::Ub)))
            .unwrap()
            .0
            / 160000.0;
        println!(
            "mpc R*({s0},{s1}) q ({qi0},{qi1}) rho {:.4} WuTub {h:.2}: {}",
            g.spectral_radius(),
            step_info(&g)
        );
    }
}
