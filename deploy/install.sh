#!/usr/bin/env bash
# Installs the four binaries (agent, sensor-node, sim-harness, bus-probe) from this
# checkout, release build, into ROOT/bin (default ~/.cargo/bin):
#
#   deploy/install.sh                    # ~/.cargo/bin
#   deploy/install.sh --root /usr/local  # /usr/local/bin (as root)
#
# Needs Rust (rustup) and a C compiler; the versions in Cargo.lock are used (--locked).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
# One target folder for the four: the shared dependencies are built once.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$here/target/install}"
for crate in agent sensor-node sim-harness bus-schema/probe; do
  cargo install --locked --path "$here/$crate" "$@"
done
