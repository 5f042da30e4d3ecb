#!/usr/bin/env bash
# The recipe's goal table (issues 13 and 22 item 4): our recipe (`explorer train` with no
# other option than reward, level, bodies, seed and folder) for every reward, level and body
# preset, each run tested on 2,500 held-out games (`explorer eval --episodes 2500`, test seed
# 1: neither the training games nor the validation games of checkpoint selection, nor the
# games of seed 777 that settings were screened on), and the scripted Expert on the very
# same games (`explorer eval --expert`, once per cell: every seed of a cell meets the same
# test games).
#
#   scripts/recipe_table.sh OUT [SEEDS] [LEVELS] [BODIES] [REWARDS]
#   # defaults: "1 2 3", "0 1 2 3", "reference table1", "facing"
#   # TRAIN_ARGS="--cover-rule 5,1,sweep" adds options to every `explorer train`
#
# Writes OUT/<reward>-<bodies>-l<level>-s<seed>/ (run folders; `facing` runs keep the older
# name OUT/<bodies>-l<level>-s<seed>/), OUT/<reward>-<bodies>-l<level>-expert.json,
# OUT/results.jsonl (one `eval --json` line per run, with `ct_s`: the training wall time plus
# the validation games of checkpoint selection, and the Expert's WR and mean steps on the
# same games) and prints a Markdown table. One thread per run (the CT bounds are per core).
# About 1 minute per run on one core; JOBS=2 runs two at once.
set -euo pipefail
out=${1:?usage: scripts/recipe_table.sh OUT [SEEDS] [LEVELS] [BODIES] [REWARDS]}
seeds=${2:-1 2 3}
levels=${3:-0 1 2 3}
bodies=${4:-reference table1}
rewards=${5:-facing}
explorer=${EXPLORER:-target/release/explorer}
jobs=${JOBS:-1}
mkdir -p "$out"

run_name() { # reward bodies level seed
  if [[ $1 == facing ]]; then echo "$out/$2-l$3-s$4"; else echo "$out/$1-$2-l$3-s$4"; fi
}

one_run() { # reward bodies level seed
  local run
  run=$(run_name "$@")
  if [[ ! -f "$run/eval.json" ]]; then
    rm -rf "$run"
    # shellcheck disable=SC2086 # TRAIN_ARGS is a list of options
    "$explorer" train --reward "$1" --level "$3" --bodies "$2" --seed "$4" --out "$run" ${TRAIN_ARGS:-} 2> "$run.log" \
      || { cat "$run.log"; return 1; }
    "$explorer" eval --run "$run" --episodes 2500 --json > "$run/eval.json.tmp"
    mv "$run/eval.json.tmp" "$run/eval.json"
  fi
}

one_expert() { # reward bodies level first-seed
  local run expert
  run=$(run_name "$@")
  expert="$out/$1-$2-l$3-expert.json"
  if [[ ! -f "$expert" ]]; then
    "$explorer" eval --run "$run" --expert --episodes 2500 --json > "$expert.tmp"
    mv "$expert.tmp" "$expert"
  fi
}

first_seed=${seeds%% *}
tasks=()
for r in $rewards; do for b in $bodies; do for l in $levels; do for s in $seeds; do
  tasks+=("$r $b $l $s")
done; done; done; done
running=0
for t in "${tasks[@]}"; do
  # shellcheck disable=SC2086
  one_run $t &
  running=$((running + 1))
  if (( running >= jobs )); then wait -n; running=$((running - 1)); fi
done
wait
for r in $rewards; do for b in $bodies; do for l in $levels; do
  one_expert "$r" "$b" "$l" "$first_seed"
done; done; done

for t in "${tasks[@]}"; do
  # shellcheck disable=SC2086
  set -- $t
  run=$(run_name "$@")
  # CT: the training wall time plus the checkpoint selection's validation games.
  ct=$(tail -n 1 "$run/metrics.csv" | awk -F, '{print $NF}')
  val=$(awk -F, 'NR > 1 {s += $NF} END {print s + 0}' "$run/validation.csv" 2>/dev/null || echo 0)
  python3 - "$run/eval.json" "$out/$1-$2-l$3-expert.json" "$ct" "$val" "$4" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
e = json.load(open(sys.argv[2]))
d["ct_s"] = float(sys.argv[3]) + float(sys.argv[4])
d["seed_run"] = int(sys.argv[5])
d["expert_wr"], d["expert_mean_steps"] = e["wr"], e["mean_steps"]
print(json.dumps(d))
PY
done > "$out/results.jsonl"
python3 - "$out/results.jsonl" <<'PY'
import json, sys, collections
rows = [json.loads(l) for l in open(sys.argv[1])]
cells = collections.defaultdict(list)
for r in rows:
    cells[(r["reward"], r["bodies"], r["level"])].append(r)
print("| reward | bodies | level | test WR % per seed | mean WR % | TR % | mean steps per seed | "
      "Expert's steps (WR %), same games | policy kept at episode | CT s per seed |")
print("|---|---|---|---|---:|---|---|---|---|---|")
for (rw, b, l), rs in sorted(cells.items()):
    wr = " / ".join(f"{100*r['wr']:.2f}" for r in rs)
    mean_wr = 100 * sum(r["wr"] for r in rs) / len(rs)
    tr = " / ".join(f"{100*r['tr']:.2f}" for r in rs)
    st = " / ".join(f"{r['mean_steps']:.0f}" for r in rs)
    ex = f"{rs[0]['expert_mean_steps']:.0f} ({100*rs[0]['expert_wr']:.2f})"
    ct = " / ".join(f"{r['ct_s']:.0f}" for r in rs)
    kept = " / ".join(str(r.get("policy_episode", "")) for r in rs)
    print(f"| {rw} | {b} | {l} | {wr} | {mean_wr:.2f} | {tr} | {st} | {ex} | {kept} | {ct} |")
PY
