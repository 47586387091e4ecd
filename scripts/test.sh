#!/usr/bin/env bash
# The one test command: everything the issues ask for, on a fresh machine.
#
#   scripts/test.sh
#
# Installs what it needs when missing (rustfmt/clippy components, the thumbv7em-none-eabihf
# target, qemu-system-arm, chromium, a Python venv with the `mcap` reader, `jsonschema`, `control` and
# `scipy` in .venv), then runs, building
# each thing once and reusing it:
#   1. cargo fmt --check (workspace and firmware)
#   2. cargo clippy --all-targets -D warnings (workspace; firmware for its target), and
#      cargo doc with warnings denied (no broken intra-doc links)
#   3. every Rust test of the workspace (unit, integration, paper reproductions, CLI end to end,
#      `vsa report`'s HTML page rendered in headless Chromium), vsa-core's `alloc` feature on
#   4. vsa-cli's library without the `cli` feature (no clap, indicatif, ctrlc in its tree), and
#      vsa-core (no alloc) and the vsa-qbmove codec checked by clippy for thumbv7em-none-eabihf
#   5. the firmware for Cortex-M4F and Cortex-M7 under QEMU, compared bit for bit with the host
#   6. `vsa damp`, `vsa kick`, `vsa ilc`, `vsa energy` and `vsa throw` write MCAPs that Python's `mcap` package reads back with the
#      expected topics, schemas and message counts, every message valid against its schema file
#      (Python's `jsonschema`: Foxglove's official schemas, our vsa.* schemas); the logs of
#      `vsa damp` runs stopped by SIGINT and SIGKILL are read by it too
#   7. the steady-state LQR of vsa-core against python-control's `control.lqr` (K, S and the
#      closed-loop eigenvalues on systems of every size up to 8 states x 4 inputs)
#   8. crates/vsa-py: the abi3 wheel built by pip (maturin), installed; its stubs checked by
#      mypy.stubtest; its pytest suite (cross-checks with python-control, scipy, CasADi, mcap;
#      a sweep on a dask LocalCluster)
#   9. the libFuzzer target on the qbmove frame decoder for a short while, built as cargo fuzz
#      builds it (its sanitizer flags are nightly features; RUSTC_BOOTSTRAP=1 enables them on the
#      stable toolchain, the only one here)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
step() { printf '\n==> [%s, %d s in] %s\n' "$(date +%T)" "$SECONDS" "$*" >&2; }
as_root() {
    if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo -n "$@"; else
        echo "need root to run: $*" >&2
        return 1
    fi
}

step "tools"
for c in rustfmt clippy; do
    rustup component list --installed | grep -q "^$c" || rustup component add "$c"
done
rustup target list --installed | grep -qx thumbv7em-none-eabihf || rustup target add thumbv7em-none-eabihf
if ! command -v qemu-system-arm >/dev/null; then
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends qemu-system-arm
fi
# Headless Chromium renders `vsa report --html` in cli_report.rs (VSA_REQUIRE_CHROMIUM below).
if ! command -v chromium >/dev/null; then
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core
fi
VENV="$ROOT/.venv"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/python" -c 'import mcap, jsonschema, control, scipy, pytest, mypy, casadi, dask.distributed' 2>/dev/null ||
    "$VENV/bin/pip" install -q -r tests/python/requirements.txt

step "cargo fmt --check"
cargo fmt --all --check
cargo fmt --manifest-path examples/firmware/Cargo.toml --check

# One feature set for every host build of the workspace (clippy checks, tests, the examples, the
# `vsa` binary, the firmware comparison, the wheel): cargo builds each crate once and every later
# step reuses it. vsa-core's `alloc` is in it, so its Box/Vec impls and their tests are built and
# run with the rest; vsa-core without `alloc` (and without std) is what the no_std checks below
# and the firmware build.
FEATURES=(--features vsa-core/alloc)

step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets "${FEATURES[@]}" -- -D warnings
(cd examples/firmware && cargo clippy --release -- -D warnings)

step "cargo doc -D warnings (every crate, every feature: no broken links)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --all-features --no-deps -q

step "cargo test (workspace; the HTML report in headless Chromium is required)"
VSA_REQUIRE_CHROMIUM=1 cargo test --workspace "${FEATURES[@]}"
# What cargo test built, run directly below (cargo run -p would resolve features for one package
# and rebuild).
VSA="$ROOT/target/debug/vsa"
LQR_CASES="$ROOT/target/debug/examples/lqr_cases"
for bin in "$VSA" "$LQR_CASES"; do
    [ -x "$bin" ] || { echo "cargo test did not build $bin" >&2; exit 1; }
done

step "vsa-cli's library without its CLI crates (--no-default-features: no clap, indicatif, ctrlc)"
cargo clippy -p vsa-cli --no-default-features --lib -- -D warnings
if cargo tree -p vsa-cli --no-default-features -e normal --prefix none | grep -E '^(clap|indicatif|ctrlc) '; then
    echo "vsa-cli's library pulls in a CLI crate without the cli feature" >&2
    exit 1
fi

step "no_std: vsa-core (no alloc) and the vsa-qbmove codec checked by clippy for thumbv7em-none-eabihf"
# Type-checked and linted as the firmware sees them (no std, no alloc, warnings denied); the
# firmware step below compiles and links vsa-core for two Cortex-M CPUs.
cargo clippy -p vsa-core -p vsa-qbmove --lib --target thumbv7em-none-eabihf -- -D warnings

step "firmware under QEMU (Cortex-M4F on mps2-an386, Cortex-M7 on mps2-an500)"
scripts/firmware.sh

step "check_mcap.py fails on what Foxglove's schema rejects (Python's own mcap writer)"
"$VENV/bin/python" tests/python/test_check_mcap.py

step "vsa damp -> MCAP read back by Python's mcap, every message validated with jsonschema"
mkdir -p target/ci
"$VSA" damp --out target/ci/damp.mcap
"$VENV/bin/python" tests/python/check_mcap.py target/ci/damp.mcap --expect tests/python/damp_expect.json

step "vsa kick -> MCAP read back by Python's mcap, every message validated with jsonschema"
"$VSA" kick --one-switch --out target/ci/kick.mcap
"$VENV/bin/python" tests/python/check_mcap.py target/ci/kick.mcap --expect tests/python/kick_expect.json

step "vsa ilc -> MCAP read back by Python's mcap, every message validated with jsonschema"
"$VSA" ilc --experiment 2 --iterations 3 --out target/ci/ilc.mcap
"$VENV/bin/python" tests/python/check_mcap.py target/ci/ilc.mcap --expect tests/python/ilc_expect.json

step "vsa energy -> MCAP read back by Python's mcap, every message validated with jsonschema"
"$VSA" energy --out target/ci/energy.mcap
"$VENV/bin/python" tests/python/check_mcap.py target/ci/energy.mcap --expect tests/python/energy_expect.json

step "vsa throw -> MCAP read back by Python's mcap, every message validated with jsonschema"
"$VSA" throw --steps 200 --sea-presets 0.575 --max-iterations 30 --quiet \
    --out target/ci/throw.mcap --plot target/ci/throw.png > /dev/null
"$VENV/bin/python" tests/python/check_mcap.py target/ci/throw.mcap --expect tests/python/throw_expect.json

step "vsa report on the five logs above (tables, PNGs, the HTML page)"
for e in damp kick ilc energy throw; do
    "$VSA" report "target/ci/$e.mcap" --html --out "target/ci/${e}_report" >/dev/null
done

step "logs cut short by SIGINT and SIGKILL (kept by cli_report.rs) read by Python's mcap"
"$VENV/bin/python" tests/python/check_cut_logs.py \
    --interrupted target/ci/report/interrupted.mcap --killed target/ci/report/killed.mcap

step "steady-state LQR against python-control's control.lqr (K, S, E; n 1..8 x m 1..4)"
"$LQR_CASES" >target/ci/lqr_cases.json
"$VENV/bin/python" tests/python/check_lqr.py target/ci/lqr_cases.json

step "crates/vsa-py: pip builds the abi3 wheel (maturin), installs it; its stubs (mypy.stubtest) and tests (pytest)"
# The dev profile and the workspace's target directory: the build reuses what cargo test built
# (a user's `pip install` builds release; see the README). pip builds the wheel through maturin
# as `pip install ./crates/vsa-py` does; the one wheel must be abi3 (every CPython >= 3.11).
rm -rf target/ci/wheel
CARGO_TARGET_DIR="$ROOT/target" MATURIN_PEP517_ARGS="--profile dev ${FEATURES[*]}" \
    "$VENV/bin/pip" wheel -q --no-deps -w target/ci/wheel ./crates/vsa-py
WHEEL=$(ls target/ci/wheel/vsa-*.whl)
case "$(basename "$WHEEL")" in
    vsa-*-cp311-abi3-*.whl) ;;
    *) echo "the wheel is not abi3 (cp311-abi3): $WHEEL" >&2; exit 1 ;;
esac
"$VENV/bin/pip" install -q --force-reinstall --no-deps "$WHEEL"
"$VENV/bin/python" -m mypy.stubtest vsa
"$VENV/bin/python" -m pytest -q crates/vsa-py/tests

step "fuzz the qbmove frame decoder (${VSA_FUZZ_SECS:-15} s)"
# What `cargo fuzz run decoder` does (libFuzzer's coverage instrumentation and AddressSanitizer,
# release, for the host target so build scripts stay uninstrumented), without installing
# cargo-fuzz first: that install alone compiled for minutes on every fresh machine.
# `cargo fuzz run decoder` works the same for a developer who has cargo-fuzz.
FUZZ_FLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4"
FUZZ_FLAGS+=" -Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table"
FUZZ_FLAGS+=" -Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Zsanitizer=address"
FUZZ_FLAGS+=" -Cdebug-assertions -Coverflow-checks"
HOST=$(rustc -vV | sed -n 's/^host: //p')
(cd crates/vsa-qbmove/fuzz &&
    RUSTC_BOOTSTRAP=1 RUSTFLAGS="$FUZZ_FLAGS" cargo build -q --release --target "$HOST" --bin decoder &&
    mkdir -p corpus/decoder &&
    "target/$HOST/release/decoder" -max_total_time="${VSA_FUZZ_SECS:-15}" corpus/decoder 2>&1 | tail -n 3)

step "all checks passed"
