#!/usr/bin/env bash
# Runs the core's tests natively and in Node (wasm-pack's Node runner), prints
# how many ran in each, and fails unless both ran the same tests.
set -euo pipefail
cd "$(dirname "$0")/.."

count() { grep -Eo 'test result: ok\. [0-9]+ passed' | awk '{s += $4} END {print s + 0}'; }

native_log=$(mktemp)
node_log=$(mktemp)
trap 'rm -f "$native_log" "$node_log"' EXIT

cargo test -p csa-core 2>&1 | tee "$native_log" | grep -E '^test result' || true
wasm-pack test --node core 2>&1 | tee "$node_log" | grep -E '^test result|^error|panicked' || true

native=$(count < "$native_log")
node=$(count < "$node_log")
if grep -q 'test result: FAILED' "$native_log" "$node_log" || ! grep -q 'test result: ok' "$node_log"; then
  echo "core tests failed; see the output above" >&2
  tail -40 "$node_log" >&2
  exit 1
fi
echo "csa-core tests: $native passed natively, $node passed in Node"
if [ "$native" != "$node" ]; then
  echo "the native and Node runs differ in count" >&2
  exit 1
fi
