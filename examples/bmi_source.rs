//! A BMI source: anything that publishes `bmi/command` every 100 ms can steer the chair.
//!
//! This one is a "button": it watches `plant/state` and asks for a left evasion once, when the
//! chair has driven 2.3 m. A real source (an EEG classifier, a switch, an eye tracker) publishes
//! the same sample; point `processes.classifier.binary` at it.

use stack_config::AnyConfig;
use stack_ipc::{BmiCommand, ClassifierCounters, Header, PlantState, WheelchairState, bmi_class};
use stack_shell::{Loop, join, newest_valid};

fn main() {
    let j = join("bmi_source");
    let AnyConfig::Wheelchair(cfg) = &j.scenario else {
        j.not_in("flexible-arm")
    };
    let states = j.subscriber::<PlantState>();
    let mut out = j.publisher::<BmiCommand>();
    let (mut x, mut pressed) = (0.0, false);
    let mut counters = ClassifierCounters::default();
    Loop::new(&j, cfg.bmi.rate_hz).run(|tick, stats| {
        if let Some(s) = newest_valid(&states, stats, WheelchairState::from_sample) {
            x = s.x;
        }
        let press = !pressed && x >= 2.3;
        pressed |= press;
        let cmd = BmiCommand {
            header: Header {
                seq: 0,
                stamp_ns: tick.now_ns,
            },
            class: if press {
                bmi_class::LEFT
            } else {
                bmi_class::NONE
            },
            value: if press { 0.7 } else { 0.0 },
            probabilities: if press {
                [0.0, 1.0, 0.0]
            } else {
                [1.0, 0.0, 0.0]
            },
            ..BmiCommand::default()
        };
        let _ = out.publish(cmd);
        counters.commands += 1;
        counters.evasions += press as u64;
        counters
    });
}
