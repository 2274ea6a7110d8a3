#!/usr/bin/env bash
# The two commands a newcomer needs, on a fresh Debian machine with Rust installed:
#   ./dev.sh demo   launch the default wheelchair scenario as a process graph and print the summary
#   ./dev.sh arm    seed 001: synthesise the flexible arm's controllers, analyse them, launch the graph
#   ./dev.sh test   run the whole test suite (what CI runs)
#   ./dev.sh test --quick   the edit loop: every crate's unit tests and the fast integration tests
# Each installs what is missing first (Debian's libopenblas-dev, which clarabel's SDP support links).
set -euo pipefail
cd "$(dirname "$0")"

need_deps() {
    local missing=()
    dpkg -s libopenblas-dev >/dev/null 2>&1 || missing+=(libopenblas-dev)
    dpkg -s pkg-config >/dev/null 2>&1 || missing+=(pkg-config)
    # systemd-analyze verify checks the units of `stack deploy` (tests/tests/processes/deploy.rs).
    command -v systemd-analyze >/dev/null 2>&1 || missing+=(systemd)
    # The independent MCAP reader (need_mcap_python) needs a Python with venv and ensurepip.
    if ! command -v python3 >/dev/null 2>&1; then missing+=(python3 python3-venv)
    elif ! python3 -c 'import ensurepip, venv' >/dev/null 2>&1; then missing+=(python3-venv); fi
    if [ ${#missing[@]} -gt 0 ]; then
        echo "dev.sh: installing ${missing[*]}" >&2
        local sudo=""
        [ "$(id -u)" -eq 0 ] || sudo="sudo"
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
    fi
    command -v cargo >/dev/null || { echo "dev.sh: cargo not found: install Rust (rustup) first" >&2; exit 1; }
}

# A venv under target/ with the pinned requirements `req`; without python3 / venv / pip the
# tests that need it say they skip (`what`).
need_python_venv() {
    local venv=$1 req=$2 what=$3
    if [ -x "$venv/bin/python" ] && cmp -s "$req" "$venv/requirements.txt"; then return 0; fi
    if ! python3 -m venv "$venv" >/dev/null 2>&1 \
        || ! "$venv/bin/pip" install -q --disable-pip-version-check -r "$req" >/dev/null 2>&1; then
        echo "dev.sh: no Python venv with $req: $what will skip" >&2
        rm -rf "$venv"
        return 0
    fi
    cp "$req" "$venv/requirements.txt"
}

# The independent MCAP reader of tests/tests/processes/recorder.rs (tools/mcap_check/requirements.txt).
need_mcap_python() {
    need_python_venv target/py-mcap tools/mcap_check/requirements.txt "the recorder's Python reader checks"
}

# The independent LSL client of tests/tests/processes/lsl_graph.rs (pylsl with its bundled liblsl,
# tools/lsl/requirements.txt).
need_lsl_python() {
    need_python_venv target/py-lsl tools/lsl/requirements.txt "the LSL tests"
}

case "${1:-}" in
    demo)
        need_deps
        cargo build --release --workspace --bins
        exec ./target/release/stack launch --summary-json target/demo-summary.json "${@:2}"
        ;;
    arm)
        need_deps
        cargo build --release --workspace --bins
        ./target/release/stack synth config/flexible_arm.toml
        ./target/release/stack arm-study config/flexible_arm.toml --out target/figures
        exec ./target/release/stack launch config/flexible_arm.toml --summary-json target/arm-summary.json "${@:2}"
        ;;
    test)
        need_deps
        need_mcap_python
        need_lsl_python
        # Every platform's crate files: tests/tests/quick/layout.rs runs `cargo metadata --offline`.
        cargo fetch
        cargo build --workspace --bins
        if [ "${2:-}" = "--quick" ]; then
            # Unit tests of every crate, then the integration tests that run in seconds (one-shot
            # commands, bad input, layout, the config's shipped files, the node's wiring).
            cargo test --workspace --lib --bins
            cargo test -p stack-tests --test quick
        else
            cargo test --workspace --all-targets
        fi
        ;;
    *)
        echo "usage: ./dev.sh demo | arm | test [--quick]" >&2
        exit 2
        ;;
esac
