//! The fast integration tests, one binary (`cargo test -p stack-tests --test quick`, part of
//! `./dev.sh test --quick`): the one-shot commands, bad input, the crate layout, the repository's
//! self-containment, the generated reference pages, the node wiring and the default graph end to end. Seconds each.

mod agreement;
mod bad_input;
mod cli;
mod graph;
mod layout;
mod reference_pages;
mod self_contained;
