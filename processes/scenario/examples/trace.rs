//! Prints the default manoeuvre's metrics for each DAC order set (a quick look; `stack dac-study`
//! is the reproducible command).
fn main() {
    for orders in [vec![0u8], vec![1], vec![2], vec![0, 1], vec![0, 1, 2]] {
        let mut cfg = stack_config::default_wheelchair();
        cfg.dac.orders = orders.clone();
        let r = stack_scenario::run(&cfg, 20.0, false).unwrap();
        println!(
            "{orders:?}: J_int {:.4} J_mpc {:.3} TV {:.1} rate {:.0} jerk {:.1} counts {:?} coll {} clear {:?}",
            r.tracking_cost_integral,
            r.tracking_cost,
            r.input_total_variation_nm,
            r.peak_input_rate_nmps,
            r.peak_jerk_mps3,
            r.dac_order_counts,
            r.collisions,
            r.min_clearance_m
        );
    }
}
