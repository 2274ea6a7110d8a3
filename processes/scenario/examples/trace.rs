fn main() {
    let cfg = stack_config::default_wheelchair();
    let r = stack_scenario::run(&cfg, 20.0, true).unwrap();
    for s in r.trace.iter().step_by(5) {
        println!(
            "t={:5.1} v={:6.3} w={:6.3} x={:6.2} y={:6.2} th={:6.2} u=({:6.2},{:6.2}) ref=({:5.2},{:5.2})",
            s.t,
            s.state[0],
            s.state[1],
            s.state[2],
            s.state[3],
            s.state[4],
            s.u[0],
            s.u[1],
            s.reference[0],
            s.reference[1]
        );
    }
    println!("{:?}", r.dac_mode_ticks);
}
