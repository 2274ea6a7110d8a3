//! The BMI command source. So far: the scripted source, which publishes the commands given at
//! times in the graph config (seed 000 §6's experiments are scripted), so the scenario runs before
//! the EEG pipeline exists; and the first parts of the EEG pipeline (seed 000 §2.1): a strict
//! EDF+ reader ([`edf`]) and Welch's periodogram with the seed's 2 Hz components ([`welch`]). The
//! classifier (kernel SVM, feature selection) will publish the same `bmi/command` topic.

pub mod cv;
pub mod debounce;
pub mod edf;
pub mod features;
pub mod model;
pub mod online;
pub mod probability;
pub mod replay;
pub mod script;
pub mod svm;
pub mod synthetic;
pub mod welch;
