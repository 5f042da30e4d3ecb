#!/usr/bin/env bash
# Fault and concurrency probe of the `explorer` binary (issue 24 item 8): each case is run
# ROUNDS times and the script prints how many held. Exits 1 if any did not.
#
#   scripts/fault_probe.sh [--quick] [BINARY]     (default: target/release/explorer)
#
# Cases:
#   writers  two `train` started together on one new folder: exactly one exits 0, the other
#            is refused (exit 1 or 2), and metrics.csv holds one header and every episode once
#   kill     `train` killed (SIGKILL) at a random moment, then the same command with --resume:
#            metrics.csv (all but wall_s) equals an uninterrupted run's
#   flip     one byte of a checkpoint's tensor file flipped: resume and eval refuse it with
#            exit 1 or 2 and a message naming the file (no panic: 101, no abort: 134)
#   huge     huge counts and durations on the command line: exit 2, never 101 or 134
set -uo pipefail
ROUNDS=20
if [ "${1:-}" = "--quick" ]; then ROUNDS=2; shift; fi
BIN=${1:-target/release/explorer}
[ -x "$BIN" ] || { echo "no binary at $BIN (build it: cargo build --release)" >&2; exit 2; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
BASE=(train --level 0 --checkpoint-every 10 --validate-every 0 --threads 1 --seed 7)
TRAIN=("${BASE[@]}" --episodes 150)
strip_wall() { sed 's/,[^,]*$//' "$1"; }
failed=0
report() { # name held rounds
  echo "$1: $2 of $3 held"
  [ "$2" = "$3" ] || failed=1
}

# The uninterrupted reference run.
"$BIN" "${TRAIN[@]}" --out "$WORK/ref" > /dev/null 2>&1 || { echo "the reference run failed" >&2; exit 1; }
strip_wall "$WORK/ref/metrics.csv" > "$WORK/ref.csv"

held=0
for r in $(seq 1 "$ROUNDS"); do
  d="$WORK/w$r"
  "$BIN" "${TRAIN[@]}" --out "$d" > /dev/null 2> "$d.a.err" & pa=$!
  "$BIN" "${TRAIN[@]}" --out "$d" > /dev/null 2> "$d.b.err" & pb=$!
  wait $pa; ca=$?; wait $pb; cb=$?
  ok=0
  if { [ $ca = 0 ] && { [ $cb = 1 ] || [ $cb = 2 ]; }; } || { [ $cb = 0 ] && { [ $ca = 1 ] || [ $ca = 2 ]; }; }; then
    strip_wall "$d/metrics.csv" | cmp -s - "$WORK/ref.csv" && ok=1
  fi
  [ $ok = 1 ] && held=$((held + 1)) || echo "  writers round $r: exit codes $ca $cb" >&2
done
report writers $held "$ROUNDS"

held=0
for r in $(seq 1 "$ROUNDS"); do
  d="$WORK/k$r"
  "$BIN" "${TRAIN[@]}" --out "$d" > /dev/null 2>&1 & p=$!
  sleep "$(( RANDOM % 2 )).$(( RANDOM % 10 ))$(( RANDOM % 10 ))"  # 0-2 s: before, inside or after the run
  kill -9 $p 2> /dev/null; wait $p 2> /dev/null
  if [ -f "$d/config.json" ]; then
    "$BIN" "${TRAIN[@]}" --out "$d" --resume > /dev/null 2> "$d.err"; c=$?
  else # killed before the run existed: the same command starts it
    "$BIN" "${TRAIN[@]}" --out "$d" > /dev/null 2> "$d.err"; c=$?
  fi
  if [ $c = 0 ] && strip_wall "$d/metrics.csv" | cmp -s - "$WORK/ref.csv"; then
    held=$((held + 1))
  else
    echo "  kill round $r: resume exit $c: $(head -c 200 "$d.err")" >&2
  fi
done
report kill $held "$ROUNDS"

held=0
for r in $(seq 1 "$ROUNDS"); do
  d="$WORK/f$r"
  cp -r "$WORK/ref" "$d"
  f="$d/checkpoint/tensors.safetensors"
  size=$(stat -c %s "$f")
  off=$(( (RANDOM * 32768 + RANDOM) % size ))
  byte=$(od -An -tu1 -j "$off" -N1 "$f" | tr -d ' ')
  printf "$(printf '\\%03o' $(( byte ^ 255 )))" | dd of="$f" bs=1 seek="$off" conv=notrunc 2> /dev/null
  "$BIN" "${BASE[@]}" --episodes 160 --out "$d" --resume > /dev/null 2> "$d.r.err"; c1=$?
  "$BIN" eval --run "$d" --last-checkpoint --episodes 5 > /dev/null 2> "$d.e.err"; c2=$?
  if { [ $c1 = 1 ] || [ $c1 = 2 ]; } && { [ $c2 = 1 ] || [ $c2 = 2 ]; } \
     && grep -q "tensors.safetensors" "$d.r.err" && grep -q "tensors.safetensors" "$d.e.err"; then
    held=$((held + 1))
  else
    echo "  flip round $r (byte $off): exit $c1 $c2: $(head -c 200 "$d.r.err")" >&2
  fi
done
report flip $held "$ROUNDS"

HUGE=(
  "eval --run $WORK/ref --episodes 18446744073709551615"
  "eval --run $WORK/ref --episodes 1000000000000"
  "baseline --episodes 1000000000000"
  "bench env --seconds 1e30"
  "train --validation-games 18446744073709551615 --out $WORK/h1"
  "train --episodes 18446744073709551615 --out $WORK/h2"
  "train --max-steps 18446744073709551615 --out $WORK/h3"
  "train --set hidden=[100000000] --out $WORK/h4"
  "grid train --batch 100000000 --out $WORK/h5"
  "experiment --max-minutes 1e30 --plan --out $WORK/h6"
  "experiment --episodes 18446744073709551615 --plan --out $WORK/h7"
)
held=0
for cmd in "${HUGE[@]}"; do
  # shellcheck disable=SC2086
  timeout 60 "$BIN" $cmd > /dev/null 2> "$WORK/huge.err"; c=$?
  if [ $c = 2 ]; then held=$((held + 1)); else echo "  huge: exit $c: $cmd" >&2; fi
done
report huge $held "${#HUGE[@]}"
exit $failed
