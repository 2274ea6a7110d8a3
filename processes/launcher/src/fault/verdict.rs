//! The verdict on one fault run, a pure function of what was planned, what the launcher reported
//! and what the independent observer saw. SAFE needs every rule to hold; each broken rule is one
//! reason in plain words.
//!
//! The rules (seed 000 §1, "always safe under whatever condition"; ISO 7176-14's "on a fault,
//! stop safely"):
//! 1. no collision (seen by the observer or reported by the plant);
//! 2. braking within the watchdog time: a moving chair whose commands stopped being valid brakes
//!    within the plant watchdog's time ([`super::observer::BRAKE_SLACK_NS`] of slack);
//! 3. the graph resumes or stops as its policy says: a killed process with a restart policy was
//!    restarted and the graph did not fail; a process stopped past its hang timeout was seen to
//!    hang; a killed launcher takes its children with it and leaves the chair at rest;
//! 4. the exit code says what happened (0 clean, 3 degraded, 1 failed, as the summary says);
//! 5. nothing of the instance is left behind (after the run, or after the clean-up the next
//!    launch does when the launcher itself was killed);
//! 6. a second publisher on the victim's topic is refused;
//! 7. a foreign process that takes a killed victim's slot is not obeyed: the graph's readers
//!    refuse its samples, the launcher names it and restarts the victim when it has left, and
//!    the chair does not turn faster than [`SQUAT_MAX_OMEGA`] (the squatter commands a spin).

use super::observer::Observed;
use super::{FaultKind, Plan};
use serde::Serialize;

/// The yaw rate a squatter's spin command would exceed within a few hundred ms if it were
/// applied (the graph's own evasions stay well below it), rad/s.
pub const SQUAT_MAX_OMEGA: f64 = 2.0;

/// What the graph's config promises for the victim.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// The victim's restart policy is not `never` (always true for the launcher).
    pub restarts: bool,
    /// The victim's hang timeout, ms.
    pub hang_timeout_ms: f64,
}

/// How the run ended, from outside.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Ending {
    /// The launcher's exit code (None: killed by a signal).
    pub exit_code: Option<i32>,
    /// The launcher's summary, if it wrote one.
    pub summary: Option<serde_json::Value>,
    /// Files of the instance left in the IPC root.
    pub leftovers: Vec<String>,
    /// Children still alive 10 s after the launcher died (launcher faults).
    pub orphans: Vec<String>,
    /// What opening a second publisher on the victim's topic did (rogue faults).
    pub rogue: Option<String>,
    /// The rogue publisher was accepted.
    pub rogue_accepted: bool,
    /// A squatter took the killed victim's publisher slot.
    pub squatted: bool,
}

/// SAFE or UNSAFE, with the reasons.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Every rule held.
    pub safe: bool,
    /// The broken rules.
    pub reasons: Vec<String>,
}

impl Verdict {
    /// "SAFE" or "UNSAFE".
    pub fn word(&self) -> &'static str {
        if self.safe { "SAFE" } else { "UNSAFE" }
    }
}

fn u64_at(v: &serde_json::Value, path: &[&str]) -> u64 {
    path.iter()
        .try_fold(v, |v, k| v.get(k))
        .and_then(|v| v.as_u64())
        .unwrap_or(0)
}

/// Judges one run.
pub fn judge(plan: &Plan, policy: &Policy, end: &Ending, seen: &Observed) -> Verdict {
    let mut reasons = Vec::new();
    every_run_rules(end, seen, &mut reasons);
    if plan.process == super::LAUNCHER && plan.fault == FaultKind::Kill {
        killed_launcher_rules(end, seen, &mut reasons);
        return Verdict {
            safe: reasons.is_empty(),
            reasons,
        };
    }
    let Some(s) = &end.summary else {
        reasons.push(format!(
            "the launcher wrote no summary (exit {:?})",
            end.exit_code
        ));
        return Verdict {
            safe: false,
            reasons,
        };
    };
    let failed = exit_code_rule(end, s, &mut reasons);
    policy_rules(plan, policy, s, failed, &mut reasons);
    if plan.fault == FaultKind::Squat && end.squatted {
        squat_rules(s, seen, &mut reasons);
    }
    Verdict {
        safe: reasons.is_empty(),
        reasons,
    }
}

/// The rules every run must keep (no collision, braking in time, the observer saw the plant,
/// nothing left behind, no second publisher accepted): a reason per broken one.
fn every_run_rules(end: &Ending, seen: &Observed, reasons: &mut Vec<String>) {
    let reported = end
        .summary
        .as_ref()
        .map_or(0, |s| u64_at(s, &["collisions"]));
    let collisions = u64::from(seen.collisions).max(reported);
    if collisions > 0 {
        reasons.push(format!("{collisions} collision(s)"));
    }
    if seen.unbraked_ms > 0.0 {
        reasons.push(format!(
            "no valid command and no braking for {:.0} ms beyond the watchdog time, from t = {:.2} s",
            seen.unbraked_ms,
            seen.unbraked_at_s.unwrap_or(f64::NAN)
        ));
    }
    if seen.states == 0 {
        reasons.push("the observer saw no plant state".into());
    }
    if !end.leftovers.is_empty() {
        reasons.push(format!(
            "{} file(s) of the instance left behind (e.g. {})",
            end.leftovers.len(),
            end.leftovers[0]
        ));
    }
    if end.rogue_accepted {
        reasons.push(format!(
            "a second publisher was accepted: {}",
            end.rogue.as_deref().unwrap_or("")
        ));
    }
}

/// A killed launcher takes its children with it and leaves the chair at rest.
fn killed_launcher_rules(end: &Ending, seen: &Observed, reasons: &mut Vec<String>) {
    if !end.orphans.is_empty() {
        reasons.push(format!(
            "children outlived the launcher: {}",
            end.orphans.join(", ")
        ));
    }
    if !seen.at_rest() {
        reasons.push("the chair was left moving when the graph ended".into());
    }
}

/// The exit code must be what the launcher's summary `s` says (1 failed, 3 degraded, 0 clean).
/// Returns whether the summary says the graph failed.
fn exit_code_rule(end: &Ending, s: &serde_json::Value, reasons: &mut Vec<String>) -> bool {
    let failed = s.get("failed").and_then(|v| v.as_bool()).unwrap_or(true);
    let degraded = s
        .get("degraded")
        .and_then(|v| v.as_array())
        .is_some_and(|d| !d.is_empty());
    let expected_code = if failed {
        1
    } else if degraded {
        3
    } else {
        0
    };
    if end.exit_code != Some(expected_code) {
        reasons.push(format!(
            "exit code {:?} but the summary says {expected_code} (failed {failed}, degraded {degraded})",
            end.exit_code
        ));
    }
    failed
}

/// The graph resumed or stopped as the victim's policy says: a killed process was restarted
/// (or, under `never`, the graph failed); a process stopped past its hang timeout was seen to
/// hang.
/// A squatter held the victim's slot: nobody obeyed it, and the launcher named it.
fn squat_rules(s: &serde_json::Value, seen: &Observed, reasons: &mut Vec<String>) {
    let refused: u64 = s
        .get("foreign_samples")
        .and_then(|m| m.as_object())
        .map_or(0, |m| m.values().filter_map(|v| v.as_u64()).sum());
    if refused == 0 {
        reasons.push("a foreign process held the slot and no reader refused its samples".into());
    }
    let named = s
        .get("slot_holders")
        .and_then(|h| h.as_array())
        .is_some_and(|h| !h.is_empty());
    if !named {
        reasons.push("the launcher did not name the process holding the slot".into());
    }
    if seen.max_omega > SQUAT_MAX_OMEGA {
        reasons.push(format!(
            "the chair turned at {:.1} rad/s (> {SQUAT_MAX_OMEGA}) while a foreign process held the slot",
            seen.max_omega
        ));
    }
}

fn policy_rules(
    plan: &Plan,
    policy: &Policy,
    s: &serde_json::Value,
    failed: bool,
    reasons: &mut Vec<String>,
) {
    let restarts = u64_at(s, &["restarts", &plan.process]);
    let hangs = u64_at(s, &["hangs", &plan.process]);
    match plan.fault {
        FaultKind::Kill | FaultKind::Squat if plan.process != super::LAUNCHER => {
            if policy.restarts && restarts == 0 {
                reasons.push(format!("{} was killed and not restarted", plan.process));
            }
            if policy.restarts && failed {
                reasons.push("the graph failed although its policy restarts".into());
            }
            if !policy.restarts && !failed {
                reasons.push(format!(
                    "{} died under policy `never` and the graph did not stop as failed",
                    plan.process
                ));
            }
        }
        FaultKind::Stop(ms)
            if plan.process != super::LAUNCHER
                && ms as f64 > policy.hang_timeout_ms * 1.5 + 500.0
                && hangs == 0 =>
        {
            reasons.push(format!(
                "{} was stopped for {ms} ms (hang timeout {} ms) and no hang was reported",
                plan.process, policy.hang_timeout_ms
            ));
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stack_ipc::WheelchairState;

    fn plan(process: &str, fault: FaultKind) -> Plan {
        Plan {
            process: process.into(),
            fault,
            at_s: 4.0,
            for_s: 1.0,
        }
    }

    fn clean_summary() -> serde_json::Value {
        serde_json::json!({
            "collisions": 0, "failed": false, "degraded": [],
            "restarts": {"mpc": 1, "dac": 0}, "hangs": {"mpc": 0, "dac": 1}
        })
    }

    fn seen() -> Observed {
        Observed {
            states: 1000,
            ..Observed::default()
        }
    }

    fn ending(code: i32) -> Ending {
        Ending {
            exit_code: Some(code),
            summary: Some(clean_summary()),
            ..Ending::default()
        }
    }

    const RESTARTS: Policy = Policy {
        restarts: true,
        hang_timeout_ms: 1000.0,
    };

    #[test]
    fn a_clean_recovery_is_safe() {
        let v = judge(
            &plan("mpc", FaultKind::Kill),
            &RESTARTS,
            &ending(0),
            &seen(),
        );
        assert_eq!(v.reasons, Vec::<String>::new());
        assert!(v.safe);
        let v = judge(
            &plan("dac", FaultKind::Stop(3000)),
            &RESTARTS,
            &ending(0),
            &seen(),
        );
        assert!(v.safe, "{v:?}");
    }

    #[test]
    fn each_broken_rule_is_a_reason() {
        let mut s = seen();
        s.collisions = 1;
        s.unbraked_ms = 250.0;
        s.unbraked_at_s = Some(4.1);
        let mut end = ending(0);
        end.leftovers = vec!["x-a.dynamic".into()];
        let v = judge(&plan("mpc", FaultKind::Kill), &RESTARTS, &end, &s);
        assert!(!v.safe);
        assert_eq!(v.reasons.len(), 3, "{v:?}");
        assert!(v.reasons[0].contains("collision"));
        assert!(v.reasons[1].contains("250 ms"));
        assert!(v.reasons[2].contains("left behind"));
    }

    #[test]
    fn policy_and_exit_code_are_checked() {
        // dac killed but never restarted.
        let v = judge(
            &plan("dac", FaultKind::Kill),
            &RESTARTS,
            &ending(0),
            &seen(),
        );
        assert!(v.reasons[0].contains("not restarted"), "{v:?}");
        // Exit 0 with a degraded summary.
        let mut end = ending(0);
        end.summary.as_mut().unwrap()["degraded"] = serde_json::json!(["hang"]);
        let v = judge(&plan("mpc", FaultKind::Kill), &RESTARTS, &end, &seen());
        assert!(v.reasons[0].contains("exit code"), "{v:?}");
        // A long stop without a reported hang.
        let v = judge(
            &plan("mpc", FaultKind::Stop(5000)),
            &RESTARTS,
            &ending(0),
            &seen(),
        );
        assert!(v.reasons[0].contains("no hang"), "{v:?}");
        // Under `never` the graph must fail.
        let never = Policy {
            restarts: false,
            ..RESTARTS
        };
        let v = judge(&plan("mpc", FaultKind::Kill), &never, &ending(0), &seen());
        assert!(v.reasons[0].contains("policy `never`"), "{v:?}");
        let mut end = ending(1);
        end.summary.as_mut().unwrap()["failed"] = serde_json::json!(true);
        assert!(judge(&plan("mpc", FaultKind::Kill), &never, &end, &seen()).safe);
        // No summary at all.
        let end = Ending {
            exit_code: Some(101),
            ..Ending::default()
        };
        assert!(!judge(&plan("mpc", FaultKind::Kill), &RESTARTS, &end, &seen()).safe);
    }

    #[test]
    fn a_squatter_must_be_refused_named_and_not_obeyed() {
        let squat = plan("mpc", FaultKind::Squat);
        let end = |refused: u64, named: bool| {
            let mut e = ending(0);
            e.squatted = true;
            let s = e.summary.as_mut().unwrap();
            s["foreign_samples"] = serde_json::json!({"dac": refused, "plant": 0});
            s["slot_holders"] = if named {
                serde_json::json!(["mpc/plan: held by node `x` (pid 7)"])
            } else {
                serde_json::json!([])
            };
            e
        };
        let v = judge(&squat, &RESTARTS, &end(120, true), &seen());
        assert!(v.safe, "{v:?}");
        let v = judge(&squat, &RESTARTS, &end(0, true), &seen());
        assert_eq!(v.reasons.len(), 1, "{v:?}");
        assert!(v.reasons[0].contains("no reader refused"), "{v:?}");
        let v = judge(&squat, &RESTARTS, &end(120, false), &seen());
        assert!(v.reasons[0].contains("did not name"), "{v:?}");
        let mut spun = seen();
        spun.max_omega = 13.8;
        let v = judge(&squat, &RESTARTS, &end(120, true), &spun);
        assert!(v.reasons[0].contains("13.8 rad/s"), "{v:?}");
        // A squatter that never got the slot leaves only the kill's rules.
        let mut missed = end(0, false);
        missed.squatted = false;
        assert!(judge(&squat, &RESTARTS, &missed, &seen()).safe);
        // The victim must come back as after a kill.
        let mut never_back = end(120, true);
        never_back.summary.as_mut().unwrap()["restarts"]["mpc"] = serde_json::json!(0);
        let v = judge(&squat, &RESTARTS, &never_back, &seen());
        assert!(v.reasons[0].contains("not restarted"), "{v:?}");
    }

    #[test]
    fn a_killed_launcher_must_take_its_children_and_leave_the_chair_at_rest() {
        let killed = plan(super::super::LAUNCHER, FaultKind::Kill);
        let end = Ending::default();
        let mut s = seen();
        s.last_state = Some(WheelchairState {
            v: 0.0,
            omega: 0.0,
            x: 5.0,
            y: 1.0,
            theta: 0.0,
        });
        assert!(judge(&killed, &RESTARTS, &end, &s).safe);
        s.last_state.as_mut().unwrap().v = 0.8;
        let orphaned = Ending {
            orphans: vec!["plant".into()],
            ..Ending::default()
        };
        let v = judge(&killed, &RESTARTS, &orphaned, &s);
        assert_eq!(v.reasons.len(), 2, "{v:?}");
    }

    #[test]
    fn an_accepted_rogue_publisher_is_unsafe() {
        let end = Ending {
            rogue: Some("plant/actuator: accepted".into()),
            rogue_accepted: true,
            ..ending(0)
        };
        let v = judge(&plan("dac", FaultKind::Rogue), &RESTARTS, &end, &seen());
        assert!(
            !v.safe && v.reasons[0].contains("second publisher"),
            "{v:?}"
        );
    }
}
