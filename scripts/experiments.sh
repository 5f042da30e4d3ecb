#!/usr/bin/env bash
# The experiment runs behind docs/RESULTS.md ("The paper's experiments"), in the order they
# were run (session 2, on the 2-core development machine shared with other jobs).
# Usage: scripts/experiments.sh [OUT_DIR]   (default runs/); each command resumes if rerun.
set -euo pipefail
OUT=${1:-runs}
EXPLORER=${EXPLORER:-target/release/explorer}

# 1. Random and the Expert, the full protocol (10,000 episodes, 7,500 | 2,500), every level
#    and reward, the released game's body sizes (those behind the paper's numbers).
"$EXPLORER" experiment --levels 0,1,2,3 --rewards distance,facing,pure --algos random,expert \
  --episodes 10000 --train 7500 --bodies reference --jobs 1 --out "$OUT/baselines-reference"
# 2. The same with Table 1 bodies (60 m cylinders), reward R′.
"$EXPLORER" experiment --levels 0,1,2,3 --rewards facing --algos random,expert \
  --episodes 10000 --train 7500 --bodies table1 --jobs 1 --out "$OUT/baselines-table1"
# 3. All seven at a reduced protocol (2,000 episodes, 1,500 | 500), level 0, R′, reference.
"$EXPLORER" experiment --levels 0,1 --rewards facing --algos random,expert,ddpg,sac,a3c,ppo-kl,ppo-clip \
  --episodes 2000 --train 1500 --bodies reference --jobs 1 --max-minutes 75 --out "$OUT/learners-reference"
# 4. The on-policy learners, the full protocol, levels 0–1, R′, reference.
"$EXPLORER" experiment --levels 0,1 --rewards facing --algos a3c,ppo-kl,ppo-clip \
  --episodes 10000 --train 7500 --bodies reference --jobs 1 --max-minutes 65 --out "$OUT/onpolicy-reference"
# 5. DDPG and SAC, the full protocol's test set, training capped at 30 minutes each.
"$EXPLORER" experiment --levels 0 --rewards facing --algos ddpg,sac --episodes 10000 --train 7500 \
  --train-minutes 30 --bodies reference --jobs 2 --max-minutes 45 --out "$OUT/offpolicy-reference"
# 6. One Table 3 and Figures 7–8 for R′ with reference bodies from the full-protocol cells of
#    1, 4 and 5 (they share the protocol: seed 1's stream of 10,000 games, 7,500 | 2,500).
C="$OUT/table3-reference"
mkdir -p "$C/cells"
for d in "$OUT"/baselines-reference/cells/facing-* "$OUT"/onpolicy-reference/cells/* \
         "$OUT"/offpolicy-reference/cells/*; do
  if [ -f "$d/cell.json" ]; then
    mkdir -p "$C/cells/$(basename "$d")"
    cp "$d"/cell.json "$d"/episodes.csv "$d"/config.json "$C/cells/$(basename "$d")/"
  fi
done
cat > "$C/experiment.json" <<JSON
{
  "levels": [0, 1, 2, 3], "rewards": ["facing"],
  "algos": ["random", "expert", "ddpg", "sac", "a3c", "ppo-kl", "ppo-clip"],
  "episodes": 10000, "train": 7500, "preset": "fast", "bodies": "reference",
  "collision": "swept", "seeds": [1], "train_minutes": 30, "version": "0.1.0"
}
JSON
"$EXPLORER" report "$C"
# 7. The PPOs at levels 2–3 (full protocol's test set, training capped at 12 minutes each).
"$EXPLORER" experiment --levels 2,3 --rewards facing --algos ppo-kl,ppo-clip --episodes 10000 \
  --train 7500 --train-minutes 12 --bodies reference --jobs 2 --max-minutes 32 \
  --out "$OUT/onpolicy-l23-reference"
