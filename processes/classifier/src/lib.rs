//! The BMI command source. So far: the scripted source, which publishes the commands given at
//! times in the graph config (seed 000 §6's experiments are scripted), so the scenario runs before
//! the EEG pipeline exists. The EEG classifier (Welch PSD + kernel SVM) will publish the same
//! `bmi/command` topic.

pub mod script;
