//! The BMI side of seed 000 (§2.1): from EEG to the 0 / left / right evasion command.
//!
//! Offline: a strict EDF+ reader and writer ([`edf`]), Welch's periodogram with the seed's 2 Hz
//! components ([`welch`]), windows and standardised features ([`features`]), the optional
//! second family: an 8-30 Hz causal band-pass ([`bandpass`]) and the window covariance's
//! log-Euclidean tangent vector ([`tangent`]) or, re-centred per recording at its running
//! Riemannian mean, its affine-invariant one ([`recentre`]), an RBF C-SVC by
//! LIBSVM's SMO with one-vs-one voting ([`svm`]), its online form with each support vector once
//! ([`kernel_table`], its sums in [`lanes`]), and calibrated probabilities ([`probability`]),
//! grouped cross-validation ([`cv`]), training with backward electrode selection and the model
//! file ([`model`]), synthetic EEG ([`synthetic`]). Online: the sliding-window decision every
//! 100 ms with debouncing ([`online`], [`debounce`]), the EEG stream's source ([`source`]), EEG
//! over the Lab Streaming Layer and the decisions as LSL markers ([`lsl`]), and the scripted
//! commands of the experiments ([`script`]). [`replay`] drives the online core over
//! a recording offline. The binaries `stack-classifier` and `stack-eeg-source` are thin shells.

pub mod adapt;
pub mod bandpass;
pub mod cued;
pub mod cv;
pub mod debounce;
pub mod edf;
pub mod features;
pub mod held_out;
pub mod kernel_table;
pub mod lanes;
pub mod lsl;
pub mod model;
pub mod node;
pub mod online;
pub mod probability;
pub mod recentre;
pub mod replay;
pub mod script;
pub mod source;
pub mod svm;
pub mod synthetic;
pub mod tangent;
pub mod welch;
