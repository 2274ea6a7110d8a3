//! Joining a graph for the recorder and the replay process, which take arguments beyond
//! [`ProcessArgs`] and may be added by the launcher without a `[processes]` entry (`--record`).
//! Shared by the two binaries, not part of the library: the core does not use the shell.

use stack_config::AnyConfig;
use stack_ipc::{GraphId, GraphNode, clock};
use stack_shell::{JoinError, Joined, ProcessArgs};

/// Loads the config, resolves the instance and root and creates the node `<instance>_<name>`.
pub fn join(binary: &'static str, p: &ProcessArgs) -> Result<Joined, JoinError> {
    let scenario = match &p.config {
        Some(c) => stack_config::load_any(c)?,
        None => AnyConfig::Wheelchair(Box::new(stack_config::default_wheelchair())),
    };
    let ipc = scenario.common().ipc;
    let graph = GraphId::resolve(
        p.instance.as_deref(),
        &ipc.instance,
        p.ipc_root.as_deref(),
        ipc.root.as_deref(),
    )?;
    graph.prepare_root()?;
    let node = GraphNode::new(&graph, &format!("{}_{}", graph.instance, p.name))?;
    stack_ipc::cleanup::restrict_permissions(&graph);
    Ok(Joined {
        binary,
        scenario,
        graph,
        node,
        epoch_ns: p.epoch_ns.unwrap_or_else(clock::monotonic_ns),
        name: p.name.clone(),
    })
}
