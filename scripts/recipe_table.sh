#!/usr/bin/env bash
# Issue 13's goal table: our recipe (`explorer train` with no other option than level,
# bodies, seed and folder) at every level with both body presets and seeds 1, 2, 3, each
# tested on 2,500 held-out games (`explorer eval --episodes 2500`, test seed 1: neither the
# training games nor the validation games of seed 777 that settings were chosen on).
#
#   scripts/recipe_table.sh OUT [SEEDS] [LEVELS] [BODIES]   # defaults: "1 2 3", "0 1 2 3", "reference table1"
#
# Writes OUT/<bodies>-l<level>-s<seed>/ (run folders), OUT/results.jsonl (one `eval --json`
# line per run, with `ct_s`: the training wall time plus the validation games of checkpoint
# selection) and prints a Markdown table. One thread per run (the CT bounds are per core).
# About 1 minute per run on one core.
set -euo pipefail
out=${1:?usage: scripts/recipe_table.sh OUT [SEEDS] [LEVELS] [BODIES]}
seeds=${2:-1 2 3}
levels=${3:-0 1 2 3}
bodies=${4:-reference table1}
explorer=${EXPLORER:-target/release/explorer}
mkdir -p "$out"
for b in $bodies; do
  for l in $levels; do
    for s in $seeds; do
      run="$out/$b-l$l-s$s"
      if [[ ! -f "$run/eval.json" ]]; then
        rm -rf "$run"
        "$explorer" train --level "$l" --bodies "$b" --seed "$s" --out "$run" 2> "$run.log" || { cat "$run.log"; exit 1; }
        "$explorer" eval --run "$run" --episodes 2500 --json > "$run/eval.json"
      fi
      # CT: the training wall time plus the checkpoint selection's validation games.
      ct=$(tail -n 1 "$run/metrics.csv" | awk -F, '{print $NF}')
      val=$(awk -F, 'NR > 1 {s += $NF} END {print s + 0}' "$run/validation.csv" 2>/dev/null || echo 0)
      ct=$(python3 -c "print($ct + $val)")
      python3 -c "import json,sys; d=json.load(open('$run/eval.json')); d['ct_s']=float('$ct'); d['seed_run']=$s; print(json.dumps(d))"
    done
  done
done > "$out/results.jsonl"
python3 - "$out/results.jsonl" <<'PY'
import json, sys, collections
rows = [json.loads(l) for l in open(sys.argv[1])]
cells = collections.defaultdict(list)
for r in rows:
    cells[(r["bodies"], r["level"])].append(r)
print("| bodies | level | test WR % per seed | TR % | mean steps | policy kept at episode | CT s per seed |")
print("|---|---|---|---|---|---|---|")
for (b, l), rs in sorted(cells.items()):
    wr = " / ".join(f"{100*r['wr']:.2f}" for r in rs)
    tr = " / ".join(f"{100*r['tr']:.2f}" for r in rs)
    st = " / ".join(f"{r['mean_steps']:.0f}" for r in rs)
    ct = " / ".join(f"{r['ct_s']:.0f}" for r in rs)
    kept = " / ".join(str(r.get("policy_episode", "")) for r in rs)
    print(f"| {b} | {l} | {wr} | {tr} | {st} | {kept} | {ct} |")
PY
