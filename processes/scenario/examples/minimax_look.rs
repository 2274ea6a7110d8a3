//! Quick look at the robustness study (`stack robust-study` is the reproducible command).
use stack_config::Controller;
use stack_scenario::robust_study::{grid, study, table};
fn main() {
    let cfg = stack_config::default_wheelchair();
    let pts = grid([0.08, 0.12], [0.03, 0.07], 5);
    let rows: Vec<_> = [(Controller::Nominal, 10), (Controller::MinimaxRt, 10)]
        .iter()
        .map(|&(c, n)| study(&cfg, c, n, &pts, 20.0).unwrap())
        .collect();
    print!("{}", table(&rows, pts.len()));
}
