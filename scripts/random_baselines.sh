#!/usr/bin/env bash
# The Random agent at every level, reward function and body preset (2,500 episodes, the
# size of the paper's test set), printed as the Markdown table of docs/RESULTS.md.
# Usage: scripts/random_baselines.sh [EXPLORER_BINARY]   (default: target/release/explorer)
set -euo pipefail
bin=${1:-target/release/explorer}
paper_wr=(2.24 2.04 2.04 1.08)
paper_tr=(4.90 4.45 4.25 3.86)
echo "| bodies | collision | level | WR % | TR % | miss % | mean steps | BHA | MAR (R) | MAR (R′) | MAR (R″) | paper WR % | paper TR % |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for bodies in reference table1; do
  for collision in swept discrete; do
    for level in 0 1 2 3; do
      row=""
      for reward in distance facing pure; do
        json=$("$bin" baseline --level "$level" --reward "$reward" --bodies "$bodies" \
          --collision "$collision" --episodes 2500 --seed 1 --json)
        mar=$(python3 -c "import json,sys; print(f\"{json.loads(sys.argv[1])['mar']:.3f}\")" "$json")
        row="$row | $mar"
        last=$json
      done
      python3 - "$last" "$bodies" "$collision" "$level" "$row" "${paper_wr[$level]}" "${paper_tr[$level]}" <<'PY'
import json, sys
r = json.loads(sys.argv[1])
print(f"| {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {100*r['wr']:.2f} | {100*r['tr']:.2f} | {100*r['miss']:.2f} | {r['mean_steps']:.1f} | {r['bha']:.3f}{sys.argv[5]} | {sys.argv[6]} | {sys.argv[7]} |")
PY
    done
  done
done
