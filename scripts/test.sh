#!/usr/bin/env bash
# The test command: formatting, lints, the Pinocchio reference venv, then
# every test of the workspace in release mode (the tests simulate and analyse
# many motions; the integration tests run the release binaries).
#
#   scripts/test.sh
#
# Needs: Rust via rustup (rustfmt and clippy components), python3 with venv,
# network to crates.io and PyPI on first run. Extra arguments are passed to
# `cargo test` (e.g. `scripts/test.sh -- --nocapture`).
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

START=$SECONDS
STEP=""
STEP_START=$SECONDS
DONE=()

step() {
    if [ -n "$STEP" ]; then
        DONE+=("$(printf '%-28s ok   %4ds' "$STEP" $((SECONDS - STEP_START)))")
    fi
    STEP="$1"
    STEP_START=$SECONDS
    printf '\n=== test.sh: %s\n' "$STEP" >&2
}

summary() {
    local rc=$?
    [ -n "$STEP" ] || exit "$rc"
    if [ "$rc" -eq 0 ]; then
        DONE+=("$(printf '%-28s ok   %4ds' "$STEP" $((SECONDS - STEP_START)))")
    else
        DONE+=("$(printf '%-28s FAIL %4ds (exit %d)' "$STEP" $((SECONDS - STEP_START)) "$rc")")
    fi
    printf '\n=== test.sh summary\n'
    printf '  %s\n' "${DONE[@]}"
    if [ "$rc" -eq 0 ]; then
        printf 'test.sh: all checks passed in %ds\n' $((SECONDS - START))
    else
        printf 'test.sh: FAILED at "%s" after %ds\n' "$STEP" $((SECONDS - START))
    fi
    exit "$rc"
}
trap summary EXIT

# rustfmt and clippy ship as rustup components; add them if missing.
for comp in rustfmt clippy; do
    if ! cargo "${comp/rustfmt/fmt}" --version >/dev/null 2>&1; then
        if command -v rustup >/dev/null 2>&1; then
            echo "test.sh: adding rustup component $comp" >&2
            rustup component add "$comp"
        else
            echo "test.sh: error: cargo $comp is missing and rustup is not installed" >&2
            exit 1
        fi
    fi
done

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings

step "pinocchio venv"
VENV=$(bash scripts/setup-venv.sh | tail -n 1)
export REVCTL_PYTHON="$VENV/bin/python"
echo "test.sh: REVCTL_PYTHON=$REVCTL_PYTHON" >&2

step "cargo test --release"
# --no-fail-fast: run every test binary and report all failures at once.
cargo test --workspace --release --no-fail-fast "$@"
