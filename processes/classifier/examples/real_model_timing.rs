//! Times one decision (features + SVM with probabilities) with a model trained on real data:
//! `cargo run --release -p stack-classifier --example real_model_timing -- MODEL EDF`.
use stack_classifier::edf::EdfFile;
use stack_classifier::features::{Extractor, channels};
use stack_classifier::model::Model;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(model), Some(edf)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: real_model_timing MODEL EDF");
        std::process::exit(2);
    };
    let fail = |e: String| -> ! {
        eprintln!("real_model_timing: error: {e}");
        std::process::exit(2)
    };
    let m = Model::load(std::path::Path::new(model)).unwrap_or_else(|e| fail(e));
    let f = EdfFile::read(std::path::Path::new(edf)).unwrap_or_else(|e| fail(e.to_string()));
    let ch = channels(&f).unwrap_or_else(|e| fail(e));
    let ex = Extractor::new(m.spec).unwrap_or_else(|e| fail(e));
    if ch[0].len() < m.spec.window + 80 {
        fail(format!("{edf}: recording shorter than one window"));
    }
    let sv: usize = m.svc.machines.iter().map(|(_, _, b)| b.support.len()).sum();
    let needed = m.needed_channels();
    let mut times = Vec::new();
    for k in 0..2000 {
        let start = (k * 16) % (ch[0].len() - 400);
        let t = std::time::Instant::now();
        let Some(x) = ex.features_of(&ch, start, &needed) else {
            fail("window out of range".into())
        };
        std::hint::black_box(m.classify(&x));
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{sv} support vectors over {} machines, {} features: median {:.1} us, p99 {:.1} us",
        m.svc.machines.len(),
        m.selected.len(),
        times[1000],
        times[1980]
    );
}
