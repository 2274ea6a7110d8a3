//! Quick look: minimax-exact with the DAC's orders (`stack robust-study` is the reproducible command).
use stack_config::Controller;
fn main() {
    for orders in [vec![0u8], vec![0, 1, 2]] {
        for ctl in [Controller::MinimaxRt, Controller::MinimaxExact] {
            let mut cfg = stack_config::default_wheelchair();
            cfg.mpc.horizon = 5;
            cfg.mpc.controller = ctl;
            cfg.dac.orders = orders.clone();
            let r = stack_scenario::run(&cfg, 20.0, false).unwrap();
            println!(
                "{ctl:?} {orders:?}: J {:.2} clear {:?} counts {:?}",
                r.tracking_cost_integral, r.min_clearance_m, r.dac_order_counts
            );
        }
    }
}
