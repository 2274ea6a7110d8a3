//! The whole synthesis of seed 001 from a graph config: LQG, MPC0, RMPC0 (eq. 20), RMPC1
//! (eq. 22) and RMPC1r (Q reduced by balanced truncation), each as a fixed linear controller,
//! with the report of §5.2 (H∞ norms) and the controller file the mpc process loads.

use crate::SynthError;
use crate::balance::balanced_truncation;
use crate::closed_loop::{Transfer, Weight, closed_loop};
use crate::controller::{ControllerFile, FILE_VERSION, LinearController};
use crate::lqg::Lqg;
use crate::lti::{Ss, hinf_norm};
use crate::model::Linearized;
use crate::predictive::Mpc;
use crate::youla::{Objective, YoulaResult, synthesize};
use nalgebra::DMatrix;
use serde_json::json;
use stack_config::{ArmConfig, ArmMpcSection, LqgSection};
use std::time::Instant;

/// One synthesised controller.
#[derive(Debug, Clone)]
pub struct Designed {
    /// Name.
    pub name: &'static str,
    /// Description.
    pub description: String,
    /// The controller from [z; r] to u (deviations).
    pub ss: Ss,
}

/// Everything `stack synth` computes.
#[derive(Debug, Clone)]
pub struct Design {
    /// The design model.
    pub lin: Linearized,
    /// The MPC gains (MPC0).
    pub mpc: Mpc,
    /// LQG, MPC0, RMPC0, RMPC1, RMPC1r.
    pub controllers: Vec<Designed>,
    /// The RMPC0 LMI result.
    pub rmpc0: YoulaResult,
    /// The RMPC1 LMI result.
    pub rmpc1: YoulaResult,
    /// RMPC1's Q reduced.
    pub q_reduced: Ss,
    /// Hankel singular values of RMPC1's Q (full order).
    pub hsv: Vec<f64>,
    /// Hankel singular values of the reduced Q.
    pub hsv_reduced: Vec<f64>,
    /// The two objectives (W_u T_ub in motor units, W_y T_yb).
    pub objectives: [Objective; 2],
    /// Synthesis wall times, s: (rmpc0, rmpc1).
    pub times_s: (f64, f64),
}

/// The shipped `config/flexible_arm.toml` (for tests and benches).
pub fn shipped_config() -> ArmConfig {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/flexible_arm.toml"
    );
    match stack_config::load_any(std::path::Path::new(path)) {
        Ok(stack_config::AnyConfig::FlexibleArm(c)) => *c,
        other => unreachable!("{path} is the shipped flexible-arm config: {other:?}"),
    }
}

/// The design weights of a config: its `[synth.lqg]` and `[synth.mpc]` sections.
pub fn weights(cfg: &ArmConfig) -> (LqgSection, ArmMpcSection) {
    (cfg.synth.lqg.clone(), cfg.synth.mpc.clone())
}

/// The objectives of eqs. (20)-(22): c_0 ‖W_u T_ub‖∞ with T_ub in motor-side units, and
/// c_CS ‖W_y T_yb‖∞.
pub fn objectives(cfg: &ArmConfig) -> [Objective; 2] {
    let y = &cfg.synth.youla;
    let g = cfg.arm.gear_ratio;
    [
        Objective {
            transfer: Transfer::Ub,
            weight: Weight::from_pair(y.w_u),
            coefficient: y.c0,
            scale: 1.0 / (g * g),
        },
        Objective {
            transfer: Transfer::Yb,
            weight: Weight::from_pair(y.w_y),
            coefficient: y.c_cs,
            scale: 1.0,
        },
    ]
}

/// The design model of a config.
pub fn linearized(cfg: &ArmConfig) -> Result<Linearized, SynthError> {
    Linearized::new(&cfg.arm, cfg.arm.operating_point_rad, cfg.synth.ts_s)
}

/// Runs the whole synthesis; `progress` receives one line per step.
pub fn design(
    cfg: &ArmConfig,
    verbose: bool,
    progress: &mut dyn FnMut(&str),
) -> Result<Design, SynthError> {
    let lin = linearized(cfg)?;
    let (lw, mw) = weights(cfg);
    let y = &cfg.synth.youla;
    progress("linearised at the operating point; ZOH at T_s");
    let lqg = Lqg::design(&lin, &lw)?;
    progress("LQG: continuous LQR with integral action + steady-state Kalman filter");
    let mpc = Mpc::design(&lin, &mw)?;
    progress("MPC0: receding-horizon gains (L_2, F_r) + Kalman predictor");
    let objs = objectives(cfg);
    progress(&format!(
        "RMPC0: min ||W_u T_ub||inf over an FIR Q of degree {} (eq. 20) ...",
        y.nq
    ));
    let t0 = Instant::now();
    let rmpc0 = synthesize(&lin, &mpc, y.nq, &objs[..1], verbose)?;
    let t_rmpc0 = t0.elapsed().as_secs_f64();
    progress(&format!(
        "RMPC0: gamma {:.6} (LMI), {:.6} (independent H-inf), {} variables, {:.1} s",
        rmpc0.gamma[0], rmpc0.verified[0], rmpc0.variables, t_rmpc0
    ));
    progress(&format!(
        "RMPC1: min {} gamma_0 + {} gamma_CS (eq. 22) ...",
        y.c0, y.c_cs
    ));
    let t1 = Instant::now();
    let rmpc1 = synthesize(&lin, &mpc, y.nq, &objs, verbose)?;
    let t_rmpc1 = t1.elapsed().as_secs_f64();
    progress(&format!(
        "RMPC1: gamma_0 {:.6} / {:.6}, gamma_CS {:.6} / {:.6} (LMI / H-inf), {} variables, {:.1} s",
        rmpc1.gamma[0],
        rmpc1.verified[0],
        rmpc1.gamma[1],
        rmpc1.verified[1],
        rmpc1.variables,
        t_rmpc1
    ));
    let (q_reduced, hsv) = balanced_truncation(&rmpc1.q, y.reduced_order)?;
    let hsv_reduced = crate::balance::hankel_singular_values(&q_reduced)?;
    progress(&format!(
        "RMPC1r: Q balanced-truncated from {} to {} states",
        rmpc1.q.order(),
        q_reduced.order()
    ));
    let controllers = vec![
        Designed { name: "lqg", description: "LQG: continuous LQR with integral action and Kalman filter (seed 001 §3.1), ZOH-discretised".into(), ss: lqg.controller(&lin) },
        Designed { name: "mpc0", description: "MPC0: unconstrained MPC on Δu with Kalman predictor (§3.2)".into(), ss: mpc.controller(&lin, None) },
        Designed { name: "rmpc0", description: format!("RMPC0: MPC0 + FIR Youla parameter (n_Q = {}) minimising ||W_u T_ub|| (eq. 20)", y.nq), ss: mpc.controller(&lin, Some(&rmpc0.q)) },
        Designed { name: "rmpc1", description: format!("RMPC1: MPC0 + FIR Youla parameter (n_Q = {}) minimising {} gamma_0 + {} gamma_CS (eq. 22)", y.nq, y.c0, y.c_cs), ss: mpc.controller(&lin, Some(&rmpc1.q)) },
        Designed { name: "rmpc1r", description: format!("RMPC1r: RMPC1 with Q reduced to {} states by balanced truncation", q_reduced.order()), ss: mpc.controller(&lin, Some(&q_reduced)) },
    ];
    for c in &controllers {
        let rho = closed_loop(&lin, &c.ss, Transfer::Ub).spectral_radius();
        if !(rho < 1.0) {
            return Err(SynthError::Unstable(rho));
        }
    }
    Ok(Design {
        lin,
        mpc,
        controllers,
        rmpc0,
        rmpc1,
        q_reduced,
        hsv,
        hsv_reduced,
        objectives: objs,
        times_s: (t_rmpc0, t_rmpc1),
    })
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// H∞ norms of one controller's loops: (‖W_u T_ub‖, ‖T_ub‖, ‖W_y T_yb‖, ‖T_yb‖), T_ub in
/// motor-side units.
pub fn norms(
    lin: &Linearized,
    objectives: &[Objective; 2],
    ss: &Ss,
) -> Result<[f64; 4], SynthError> {
    let [ou, oy] = objectives;
    let raw = |o: &Objective| {
        let mut g = closed_loop(lin, ss, o.transfer);
        g.c *= o.scale;
        g.d *= o.scale;
        g
    };
    Ok([
        hinf_norm(&ou.system(lin, ss))?.0,
        hinf_norm(&raw(ou))?.0,
        hinf_norm(&oy.system(lin, ss))?.0,
        hinf_norm(&raw(oy))?.0,
    ])
}

/// A controller file of named controllers around the operating point of `lin`.
pub fn controller_file(
    lin: &Linearized,
    controllers: &[(&str, &str, &Ss)],
    report: serde_json::Value,
) -> ControllerFile {
    ControllerFile {
        version: FILE_VERSION,
        ts: lin.ts,
        z0: lin.z0(),
        r0: vec![lin.x0[6], lin.x0[7]],
        u0: lin.u0.to_vec(),
        x0: lin.x0.to_vec(),
        controllers: controllers
            .iter()
            .map(|(name, description, ss)| LinearController {
                name: name.to_string(),
                description: description.to_string(),
                a: rows(&ss.a),
                b: rows(&ss.b),
                c: rows(&ss.c),
                d: rows(&ss.d),
            })
            .collect(),
        report,
    }
}

impl Design {
    /// The controller file with its report.
    pub fn file(&self) -> Result<ControllerFile, SynthError> {
        let mut table = Vec::new();
        for c in &self.controllers {
            let n = norms(&self.lin, &self.objectives, &c.ss)?;
            table.push(json!({
                "name": c.name,
                "states": c.ss.order(),
                "wu_tub_hinf": n[0], "tub_hinf_motor_units": n[1],
                "wy_tyb_hinf": n[2], "tyb_hinf": n[3],
            }));
        }
        let lmi = |r: &YoulaResult, t: f64| {
            json!({
                "gamma_lmi": r.gamma, "hinf_verified": r.verified, "variables": r.variables,
                "lmi_sides": r.lmi_sides, "status": r.status, "iterations": r.iterations,
                "solver_time_s": r.solve_time_s, "wall_time_s": t, "lmi_min_eig_rel": r.lmi_min_eig,
            })
        };
        let report = json!({
            "controllers": table,
            "rmpc0": lmi(&self.rmpc0, self.times_s.0),
            "rmpc1": lmi(&self.rmpc1, self.times_s.1),
            "hsv_q_rmpc1": self.hsv,
            "hsv_q_rmpc1r": self.hsv_reduced,
        });
        let list: Vec<(&str, &str, &Ss)> = self
            .controllers
            .iter()
            .map(|c| (c.name, c.description.as_str(), &c.ss))
            .collect();
        Ok(controller_file(&self.lin, &list, report))
    }
}

/// A controller of a file as a state space: the inverse of [`controller_file`] (for a file that
/// passed `ControllerFile::validate`, so every shape is consistent).
pub fn controller_ss(c: &LinearController, dt: f64) -> Ss {
    let m = |rows: &Vec<Vec<f64>>, cols: usize| {
        nalgebra::DMatrix::from_row_iterator(rows.len(), cols, rows.iter().flatten().copied())
    };
    let n = c.a.len();
    let nin = c.b.first().map_or(6, Vec::len);
    Ss {
        a: m(&c.a, n),
        b: m(&c.b, nin),
        c: m(&c.c, n),
        d: m(&c.d, nin),
        dt,
    }
}
