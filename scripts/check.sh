#!/usr/bin/env bash
# The test command (README, .ci/run): formatting, lints with warnings denied, the API docs with
# warnings denied, then every test of the workspace. rustfmt and clippy are installed with
# rustup where missing; a machine that cannot get them still runs the docs check and the tests
# (and says so).
set -euo pipefail
cd "$(dirname "$0")/.."
for tool in fmt clippy; do
    if ! cargo "$tool" --version >/dev/null 2>&1; then
        component=$([ "$tool" = fmt ] && echo rustfmt || echo clippy)
        rustup component add "$component" >/dev/null 2>&1 || true
    fi
done
if cargo fmt --version >/dev/null 2>&1; then
    cargo fmt --all --check
else
    echo "check.sh: rustfmt is not available: formatting not checked" >&2
fi
if cargo clippy --version >/dev/null 2>&1; then
    cargo clippy --workspace --all-targets -- -D warnings
else
    echo "check.sh: clippy is not available: lints not checked" >&2
fi
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --workspace
cargo test --workspace
