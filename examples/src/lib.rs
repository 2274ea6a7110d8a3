//! Examples of writing a process against the graph's topics; see `examples/README.md`. The
//! library is empty: the examples are the point.
