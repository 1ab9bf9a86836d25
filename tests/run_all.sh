#!/usr/bin/env bash
# All tests of tray_transport: the Rust tests, then the end-to-end rclpy suite against the
# release node over real DDS (loopback only). Exits non-zero if anything fails or if pytest
# collects no test.
#
#   tests/run_all.sh                 # everything
#   tests/run_all.sh -k service      # extra arguments go to pytest
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
VENV="${TRAY_TRANSPORT_VENV:-$REPO/.venv}"
export TRAY_TRANSPORT_VENV="$VENV"

step() { printf '\n=== %s\n' "$*"; }

step "cargo test (all Rust tests)"
cargo test --locked

# vendor/rustdds is a [patch.crates-io] path dependency, not a workspace member, so the
# cargo test above does not run its tests. Run the unit tests of the modules patched
# for malformed network input (see vendor/rustdds/TRAY_TRANSPORT_PATCH.md) with the
# features ros2-client builds it with. Its own lockfile pins the versions the root
# lockfile has; the shared target dir reuses the dependencies built above. (Its other
# tests open DomainParticipants on 52 DDS domains and need multicast: not for CI.)
step "cargo test: vendored RustDDS (malformed input regressions, patched modules)"
cargo test --locked --manifest-path vendor/rustdds/Cargo.toml --target-dir "$REPO/target" \
  --no-default-features --features mio_1 --lib -- \
  malformed_ fragment_assembler writer_send_buffer rtps_writer_proxy sequence_number writer::tests::repair \
  writer::tests::write_options writer::tests::directed writer::tests::other_readers writer::tests::durable_writer writer::tests::gap_chunks \
  interrupted_poll_tests

step "cargo build --release --bin tray_transport_node --bin tray-transport"
# The CLI too: tests/e2e/test_paths.py compares the node's path plans with its plans.
cargo build --locked --release --bin tray_transport_node --bin tray-transport
export TRAY_TRANSPORT_NODE="${TRAY_TRANSPORT_NODE:-$REPO/target/release/tray_transport_node}"

step "tests/e2e/setup.sh (venv with rclpy and the tray_transport interfaces)"
"$REPO/tests/e2e/setup.sh"

step "pytest tests/e2e (rclpy over DDS)"
set +e
"$VENV/bin/python" -m pytest "$REPO/tests/e2e" -ra "$@"
rc=$?
set -e
if [[ $rc -eq 5 ]]; then
  echo "run_all.sh: pytest collected no tests: failing" >&2
  exit 1
fi
exit $rc
