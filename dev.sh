#!/usr/bin/env bash
# The two commands a newcomer needs, on a fresh Debian machine with Rust installed:
#   ./dev.sh demo   launch the default wheelchair scenario as a process graph and print the summary
#   ./dev.sh arm    seed 001: synthesise the flexible arm's controllers, analyse them, launch the graph
#   ./dev.sh test   run the whole test suite (what CI runs)
#   ./dev.sh test --quick   the edit loop: every crate's unit tests and the fast integration tests
#   ./dev.sh docs   build the book (docs/, mdBook pinned below) into target/book/, failing on any warning
#   ./dev.sh docs --serve   build the book, then serve it on http://localhost:3000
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

# The independent iceoryx2 publisher of tests/tests/processes/origin.rs (the PyPI bindings,
# tools/iox2_client/requirements.txt).
need_iox2_python() {
    need_python_venv target/py-iox2 tools/iox2_client/requirements.txt "the independent-publisher checks"
}

# The pinned mdBook, installed once into target/tools/ (cargo install from crates.io, its own
# temporary build folder rather than the workspace's target dir). Only its `search` feature: the
# default `serve` and `watch` pull in an async web stack that doubles the install time, and
# `--serve` below serves the built book with Python's http.server instead.
MDBOOK_VERSION=0.5.4
MDBOOK=target/tools/bin/mdbook
need_mdbook() {
    if [ "$("$MDBOOK" --version 2>/dev/null)" = "mdbook v$MDBOOK_VERSION" ]; then return 0; fi
    command -v cargo >/dev/null || { echo "dev.sh: cargo not found: install Rust (rustup) first" >&2; exit 1; }
    echo "dev.sh: installing mdbook $MDBOOK_VERSION into target/tools/ (once; minutes)" >&2
    env -u CARGO_TARGET_DIR cargo install mdbook --locked --quiet --version "$MDBOOK_VERSION" \
        --no-default-features --features search --root target/tools
}

# `mdbook build docs` into target/book/; any WARN or ERROR line of its log fails the build (mdbook
# itself exits 0 on, e.g., a broken link or a page missing from SUMMARY.md).
build_book() {
    need_mdbook
    local log status=0
    log=$(mktemp)
    NO_COLOR=1 RUST_LOG=info MDBOOK_LOG=info "$MDBOOK" build docs >"$log" 2>&1 || status=$?
    if [ "$status" -ne 0 ] || grep -qE '(^|[^A-Za-z])(WARN|ERROR)([^A-Za-z]|$)' "$log"; then
        cat "$log" >&2
        rm -f "$log"
        echo "dev.sh: the book has warnings or errors (above)" >&2
        exit 1
    fi
    rm -f "$log"
    echo "dev.sh: the book is target/book/index.html" >&2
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
        need_iox2_python
        # Every platform's crate files: tests/tests/quick/layout.rs runs `cargo metadata --offline`.
        cargo fetch
        cargo build --workspace --bins
        if [ "${2:-}" = "--quick" ]; then
            # Unit tests of every crate, then the integration tests that run in seconds (one-shot
            # commands, bad input, layout, the config's shipped files, the node's wiring).
            cargo test --workspace --lib --bins
            cargo test -p stack-tests --test quick
        else
            build_book
            cargo test --workspace --all-targets
        fi
        ;;
    docs)
        build_book
        if [ "${2:-}" = "--serve" ]; then
            echo "dev.sh: serving target/book/ on http://localhost:3000 (Ctrl-C ends it)" >&2
            exec python3 -m http.server 3000 --bind 127.0.0.1 --directory target/book
        fi
        ;;
    *)
        echo "usage: ./dev.sh demo | arm | test [--quick] | docs [--serve]" >&2
        exit 2
        ;;
esac
