//! The flexible-arm controller loop (seed 001): loads the controller file of `stack synth`, runs
//! the chosen fixed linear controller at `controller.rate_hz` on `plant/state`'s measurement
//! z = [q_m; q̈] and publishes u(k) as a one-sample `mpc/plan` the DAC holds. Stats counters:
//! [0] steps, [1] stale-measurement periods (no command), [2] step time of the last period, ns.

use stack_config::ArmGraphConfig;
use stack_ipc::{Header, MpcPlan, PlantState, SolveStatus, clock, signals};
use stack_synth::controller::{ControllerFile, Stepper};
use stack_shell::{Joined, StatsReporter, fail};

const BIN: &str = "stack-mpc";

fn load(cfg: &ArmGraphConfig) -> Result<(ControllerFile, Stepper), String> {
    let path = &cfg.synth.controller_file;
    let text = std::fs::read_to_string(path).map_err(|e| {
        format!(
            "synth.controller_file {path}: cannot read ({e}); run `stack synth` on the config first"
        )
    })?;
    let file: ControllerFile = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    file.validate().map_err(|e| format!("{path}: {e}"))?;
    if (file.ts * cfg.controller.rate_hz - 1.0).abs() > 1e-9 {
        return Err(format!(
            "{path}: ts = {} s does not match controller.rate_hz = {}",
            file.ts, cfg.controller.rate_hz
        ));
    }
    if file.z0.len() != 4 || file.r0.len() != 2 || file.u0.len() != 2 {
        return Err(format!(
            "{path}: expected 4 measurements, 2 set-points, 2 inputs"
        ));
    }
    let c = file
        .controller(&cfg.controller.name)
        .map_err(|e| format!("{path}: {e}"))?;
    let stepper = Stepper::new(&file, c).map_err(|e| format!("{path}: {e}"))?;
    Ok((file, stepper))
}

/// Runs until asked to stop.
pub fn run(j: &Joined, cfg: &ArmGraphConfig) {
    let (file, mut ctrl) = match load(cfg) {
        Ok(x) => x,
        Err(e) => fail(BIN, &e),
    };
    let ports = (|| {
        Ok::<_, stack_ipc::IpcError>((
            j.node.subscriber::<PlantState>()?,
            j.node.publisher::<MpcPlan>()?,
        ))
    })();
    let (states, mut plans) = match ports {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    eprintln!(
        "{BIN}: flexible arm: controller {} ({} states) at {} Hz",
        cfg.controller.name,
        ctrl.order(),
        cfg.controller.rate_hz
    );
    let mut stats = StatsReporter::new(j);
    let period_ns = (1e9 / cfg.controller.rate_hz) as u64;
    let stale_ns = (cfg.controller.state_stale_ms * 1e6) as u64;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    let mut latest: Option<([f64; 4], u64)> = None;
    let (mut steps, mut stale) = (0u64, 0u64);
    let sp = cfg.scenario.setpoint_rad;
    let mut u = [file.u0[0], file.u0[1]];
    while !signals::stop_requested() {
        let (tick_ns, now) = ticker.wait();
        match states.latest() {
            Ok(Some(s)) => {
                let z = s.state();
                if s.dim >= 4 && z.len() >= 4 && z[..4].iter().all(|v| v.is_finite()) {
                    latest = Some(([z[0], z[1], z[2], z[3]], s.header.stamp_ns));
                } else {
                    stats.reject(
                        BIN,
                        &format!(
                            "PlantState #{}: dim {} (expected >= 4 finite entries)",
                            s.header.seq, s.dim
                        ),
                    );
                }
            }
            Ok(None) => {}
            Err(e) => eprintln!("{BIN}: {e}"),
        }
        let fresh = latest.filter(|(_, at)| now.saturating_sub(*at) <= stale_ns);
        if let Some((z, _)) = fresh {
            let t = j.scenario_time(tick_ns);
            let r = if t >= cfg.scenario.setpoint_at_s {
                [file.r0[0] + sp[0], file.r0[1] + sp[1]]
            } else {
                [file.r0[0], file.r0[1]]
            };
            let started = clock::monotonic_ns();
            if let Err(e) = ctrl.step(&z, &r, &mut u) {
                stats.reject(BIN, &e);
                continue;
            }
            let took = clock::monotonic_ns().saturating_sub(started);
            steps += 1;
            let mut plan = MpcPlan {
                header: Header {
                    seq: 0,
                    stamp_ns: now,
                },
                start_ns: tick_ns,
                period_ns,
                solve_time_ns: took,
                horizon: 1,
                nu: 2,
                nx: 0,
                status: SolveStatus::Solved as u8,
                ..MpcPlan::default()
            };
            plan.u[..2].copy_from_slice(&u);
            if let Err(e) = plans.publish(plan) {
                eprintln!("{BIN}: {e}");
            }
            stats.stats.counters[2] = took;
        } else {
            stale += 1;
        }
        stats.stats.counters[0] = steps;
        stats.stats.counters[1] = stale;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.record_ticker(&ticker);
    stats.publish_final();
    eprintln!("{BIN}: flexible arm: {steps} steps, {stale} periods without a fresh measurement");
}
