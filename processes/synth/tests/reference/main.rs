//! The synthesis against its independent references, one binary: the golden matrices of
//! python-control / slycot / scipy and the Youla robustification end to end.

mod golden;
mod youla;
