#!/usr/bin/env bash
# Build examples/firmware for a Cortex-M4F and a Cortex-M7, run it under QEMU (mps2-an386 and
# mps2-an500) on several impulse magnitudes, and check every run bit for bit against the host
# (tests/firmware_qemu.rs). Linking the #![no_main] firmware also proves that nothing in
# vsa-core's dependency tree allocates.
#
# Usage: scripts/firmware.sh            (from anywhere; exits non-zero on any failure)
# Environment:
#   VSA_FIRMWARE_IMPULSES   space-separated impulses in N m s (default below; at least 4)
#   VSA_FIRMWARE_OUT_DIR    where an386.txt / an500.txt go (default <repo>/target/firmware)
# Installs what is missing: the thumbv7em-none-eabihf target (rustup) and qemu-system-arm (apt).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FW="$ROOT/examples/firmware"
TARGET=thumbv7em-none-eabihf
OUT="${VSA_FIRMWARE_OUT_DIR:-$ROOT/target/firmware}"
read -r -a IMPULSES <<<"${VSA_FIRMWARE_IMPULSES:-0.0683 0.03 0.1 0.01 0.2 -0.05}"
QEMU_TIMEOUT_SECS=120

log() { printf 'firmware.sh: %s\n' "$*" >&2; }
die() {
    log "error: $*"
    exit 1
}

((${#IMPULSES[@]} >= 4)) || die "give at least 4 impulses (got ${#IMPULSES[@]})"
for j in "${IMPULSES[@]}"; do
    # QEMU splits -semihosting-config on commas; keep each argument one plain number-like word.
    [[ "$j" =~ ^[-+.0-9eE]+$ ]] || die "impulse '$j' is not a plain decimal number"
done

# --- tools ------------------------------------------------------------------------------------
as_root() {
    if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo -n "$@"; else
        die "need root to run: $*"
    fi
}
# rustup resolves the toolchain from the directory (rust-toolchain files), so ask from $FW.
if ! (cd "$FW" && rustup target list --installed | grep -qx "$TARGET"); then
    log "installing the $TARGET target"
    (cd "$FW" && rustup target add "$TARGET") >&2
fi
if ! command -v qemu-system-arm >/dev/null; then
    log "installing qemu-system-arm"
    as_root apt-get update -qq >&2
    as_root env DEBIAN_FRONTEND=noninteractive \
        apt-get install -y -qq --no-install-recommends qemu-system-arm >&2
fi

# --- build ------------------------------------------------------------------------------------
# RUSTFLAGS / CARGO_ENCODED_RUSTFLAGS replace the rustflags of examples/firmware/.cargo/config.toml,
# so give the whole set (linker script included) explicitly for both CPUs; a separate target dir
# per CPU keeps the two builds from invalidating each other.
US=$'\x1f'
build() { # <name> <encoded rustflags>
    local name=$1 flags=$2
    log "building for $name"
    (cd "$FW" && env -u RUSTFLAGS CARGO_ENCODED_RUSTFLAGS="$flags" \
        cargo build --release --target "$TARGET" --target-dir "$ROOT/target/firmware-$name") >&2
}
build m4 "-C${US}link-arg=-Tlink.x"
build m7 "-C${US}link-arg=-Tlink.x${US}-C${US}target-cpu=cortex-m7"
ELF_M4="$ROOT/target/firmware-m4/$TARGET/release/vsa-firmware"
ELF_M7="$ROOT/target/firmware-m7/$TARGET/release/vsa-firmware"

LLVM_SIZE="$(rustc --print sysroot)/lib/rustlib/$(rustc -vV | sed -n 's/^host: //p')/bin/llvm-size"
if [ -x "$LLVM_SIZE" ]; then
    for elf in "$ELF_M4" "$ELF_M7"; do "$LLVM_SIZE" "$elf" >&2; done
fi

# --- run --------------------------------------------------------------------------------------
mkdir -p "$OUT"
SEMI="enable=on,target=native,arg=vsa-firmware" # the first arg is argv[0]
for j in "${IMPULSES[@]}"; do SEMI+=",arg=$j"; done

run() { # <machine> <elf> <output name>
    local machine=$1 elf=$2 out="$OUT/$3.txt" err="$OUT/$3.stderr" rc=0 t0 t1
    rm -f "$out" "$err"
    t0=$(date +%s.%N)
    timeout "$QEMU_TIMEOUT_SECS" qemu-system-arm -M "$machine" -nographic \
        -semihosting-config "$SEMI" -kernel "$elf" </dev/null >"$out" 2>"$err" || rc=$?
    t1=$(date +%s.%N)
    log "$machine: $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }') s, exit $rc"
    cat "$out" >&2
    if [ -s "$err" ]; then sed 's/^/  qemu stderr: /' "$err" >&2; else rm -f "$err"; fi
    if [ "$rc" = 124 ]; then die "$machine: QEMU still running after ${QEMU_TIMEOUT_SECS} s"; fi
    [ "$rc" = 0 ] || die "$machine: the firmware failed (exit $rc); output in $out"
    local lines
    lines=$(grep -c '^impulse_nms=' "$out" || true)
    [ "$lines" = "${#IMPULSES[@]}" ] ||
        die "$machine: $lines result lines for ${#IMPULSES[@]} impulses; output in $out"
}
run mps2-an386 "$ELF_M4" an386 # Cortex-M4F: f64 in soft-float
run mps2-an500 "$ELF_M7" an500 # Cortex-M7: double-precision FPU

# --- compare with the host --------------------------------------------------------------------
log "comparing with the host (tests/firmware_qemu.rs)"
cd "$ROOT"
# Every test target of the workspace with the test command's features (scripts/test.sh), so
# cargo reuses that build (selecting one package or one target resolves the features anew and
# compiles again), filtered down to the one ignored test; its line is checked below, so a
# filter that matched nothing fails.
RESULT=$(VSA_FIRMWARE_OUT_DIR="$OUT" cargo test --workspace --features vsa-core/alloc --tests \
    -- --ignored --exact firmware_matches_host_bit_for_bit 2>&1) || {
    printf '%s\n' "$RESULT" >&2
    die "the host comparison failed"
}
grep -E '^test firmware_matches_host_bit_for_bit \.\.\. ok$' <<<"$RESULT" >&2 ||
    die "the host comparison did not run: $(grep -c '^running' <<<"$RESULT") test binaries ran, none had it"
