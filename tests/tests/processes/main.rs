//! The process-graph tests, one binary (`cargo test -p stack-tests --test processes`): whole
//! graphs through `stack launch` and `stack fault` with processes killed, stalled, loaded or
//! swapped for drivers, each test in its own iceoryx2 root. Minutes in all.

mod arm_cia402;
mod arm_graph;
mod cpu_bill;
mod deploy;
mod eeg_graph;
mod examples;
mod fault_matrix;
mod faults;
mod isolation;
mod lsl_graph;
mod odrive_hil;
mod origin;
mod realtime;
mod recorder;
mod safety;
mod stress;
mod top_iox2;
