//! The commands of README.md and the book, run (`cargo test -p stack-tests --test docs`): every
//! ```console block's `$ ` commands from the repository root with the built `stack` first on
//! PATH, each with a timeout, its output checked against the lines below it. The conventions are
//! docs/development/doc-examples.md.

mod examples;
mod harness;
mod isolation;
mod parse;
mod run;
mod unit;
