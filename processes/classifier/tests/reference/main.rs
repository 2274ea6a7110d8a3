//! The classifier against its independent references on real EEG, one binary: scikit-learn's
//! held-out protocol and pyRiemann's tangent-space families.

mod common;
mod reference_protocol;
mod tangent_reference;
