#!/usr/bin/env bash
# Coverage-guided fuzzing (cargo fuzz, libFuzzer, AddressSanitizer) of every parser of
# outside bytes: docs/fuzzing.md. Needs the nightly toolchain and cargo-fuzz
# (scripts/install.sh installs cargo-fuzz where nightly is present).
#
#   scripts/fuzz.sh smoke [SECONDS]       each target for SECONDS (default 5) from the
#                                         committed corpus, new inputs into a scratch folder
#                                         (what .ci/run does)
#   scripts/fuzz.sh run RUNS [TARGET...]  each target (default: all) for RUNS executions,
#                                         growing fuzz/corpus/TARGET (minimized after the
#                                         run); prints one JSON line per target with its
#                                         executions, coverage and time
#
# Long runs build without AddressSanitizer and with debug assertions (target/long): every
# parser and the vendored c3dio are safe Rust (no `unsafe`), so what a fuzzer can find there
# is a panic, an overflow or a hang, and debug assertions turn silent integer overflow into a
# finding; ASan's 7x slowdown (layout: 313 against 2,084 executions a second) buys nothing
# there. The smoke run keeps ASan for the unsafe code in dependencies.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
TARGETS=(board_protocol natnet c3d_import motive_csv session_config layout obj handles_csv api_body)
mode="${1:-smoke}"
if ! rustup toolchain list | grep -q '^nightly'; then
  echo "fuzz: no nightly toolchain here; cargo fuzz needs it (rustup toolchain install nightly)" >&2
  exit 1
fi
case "$mode" in
  smoke)
    cargo +nightly fuzz build --release >/dev/null
    secs="${2:-5}"
    scratch="$(mktemp -d)"
    trap 'rm -rf "$scratch"' EXIT
    for t in "${TARGETS[@]}"; do
      mkdir -p "$scratch/$t"
      cargo +nightly fuzz run --release "$t" "$scratch/$t" "corpus/$t" -- \
        -max_total_time="$secs" -max_len=65536 -print_final_stats=1 2>"$scratch/$t.log" \
        || { cat "$scratch/$t.log" >&2; echo "fuzz: $t found a crash (above)" >&2; exit 1; }
      echo "fuzz $t: $(grep -m1 -o 'stat::number_of_executed_units: *[0-9]*' "$scratch/$t.log" | grep -o '[0-9]*$') executions in ${secs} s, no crash"
    done
    ;;
  run)
    runs="${2:?RUNS}"
    shift 2
    [ $# -gt 0 ] && TARGETS=("$@")
    long=(--release --sanitizer none --debug-assertions --target-dir target/long)
    cargo +nightly fuzz build "${long[@]}" >/dev/null
    mkdir -p logs
    for t in "${TARGETS[@]}"; do
      start=$(date +%s)
      cargo +nightly fuzz run "${long[@]}" "$t" "corpus/$t" -- \
        -runs="$runs" -max_len=65536 -print_final_stats=1 2>"logs/$t.log" \
        || { tail -40 "logs/$t.log" >&2; echo "fuzz: $t found a crash (logs/$t.log)" >&2; exit 1; }
      secs=$(( $(date +%s) - start ))
      # libFuzzer leaves every unit it ever added on disk (22,849 files for session_config's
      # 3,480 that matter): keep the minimal corpus with the same coverage.
      cargo +nightly fuzz cmin "${long[@]}" "$t" "corpus/$t" >/dev/null 2>&1
      done_line=$(grep 'DONE' "logs/$t.log" | tail -1)
      cov=$(echo "$done_line" | grep -o 'cov: [0-9]*' | grep -o '[0-9]*')
      ft=$(echo "$done_line" | grep -o 'ft: [0-9]*' | grep -o '[0-9]*')
      execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "logs/$t.log" | grep -o '[0-9]*$')
      corpus=$(ls "corpus/$t" | wc -l)
      echo "{\"target\": \"$t\", \"executions\": $execs, \"coverage_edges\": $cov, \"features\": $ft, \"corpus_files\": $corpus, \"seconds\": $secs, \"crashes\": 0}"
    done
    ;;
  *) echo "usage: scripts/fuzz.sh smoke [SECONDS] | run RUNS [TARGET...]" >&2; exit 2 ;;
esac
