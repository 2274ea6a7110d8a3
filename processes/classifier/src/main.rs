//! `stack-classifier`: publishes `bmi/command` every 1 / `bmi.rate_hz` s. Source `scripted`: the
//! commands of `[[bmi.script]]`. Stats counters: [0] commands published, [1] evasion commands.

use stack_classifier::script::{Script, probabilities};
use stack_ipc::{BmiCommand, Header, bmi_flags, clock, signals};
use stack_shell::{StatsReporter, fail, join};

const BIN: &str = "stack-classifier";

fn main() {
    let j = join(BIN);
    let cfg = &j.config;
    let mut out = match j.node.publisher::<BmiCommand>() {
        Ok(p) => p,
        Err(e) => fail(BIN, &e.to_string()),
    };
    let mut stats = StatsReporter::new(&j);
    let script = Script::new(cfg.bmi.script.clone());
    let period_ns = (1e9 / cfg.bmi.rate_hz) as u64;
    let mut ticker = clock::Ticker::new(period_ns, clock::monotonic_ns(), period_ns);
    while !signals::stop_requested() {
        let (_, now) = ticker.wait();
        let (class, value) = script.at(j.scenario_time(now));
        let cmd = BmiCommand {
            header: Header {
                seq: 0,
                stamp_ns: now,
            },
            class,
            flags: bmi_flags::SCRIPTED,
            value,
            probabilities: probabilities(class),
            ..BmiCommand::default()
        };
        if let Err(e) = out.publish(cmd) {
            eprintln!("{BIN}: {e}");
        }
        stats.stats.counters[0] += 1;
        stats.stats.counters[1] += (class != 0) as u64;
        if stats.due(now) {
            stats.record_ticker(&ticker);
            stats.publish(now);
        }
    }
    stats.publish_final();
}
