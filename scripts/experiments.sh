#!/usr/bin/env bash
# The experiment runs behind docs/RESULTS.md ("The paper's experiments"), in the order they
# were run (sessions 2 and 3, on the 2-core development machine shared with other jobs).
# Usage: scripts/experiments.sh [OUT_DIR]   (default runs/). A step whose folder exists stops
# the script (exit 2): add --resume to that step to continue it.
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

# --- Session 3 ---
C="--episodes 10000 --train 7500 --jobs 2"
# 8. DDPG and SAC at levels 1–3, A3C at levels 2–3, R′, reference bodies, 6 minutes of training each.
"$EXPLORER" experiment --levels 1,2,3 --rewards facing --algos ddpg,sac $C --train-minutes 6 \
  --bodies reference --out "$OUT/offpolicy-l123-reference"
"$EXPLORER" experiment --levels 2,3 --rewards facing --algos a3c $C --train-minutes 6 \
  --bodies reference --out "$OUT/a3c-l23-reference"
# 9. Rewards R and R″ at levels 0 and 3, every learner, 1.5 minutes of training each.
"$EXPLORER" experiment --levels 0,3 --rewards distance,pure --algos ddpg,sac,a3c,ppo-kl,ppo-clip $C \
  --train-minutes 1.5 --bodies reference --out "$OUT/rewards-reference"
# 10. R′ with Table 1 bodies, every learner, levels 0–3, 1.5 minutes of training each.
"$EXPLORER" experiment --levels 0,1,2,3 --rewards facing --algos ddpg,sac,a3c,ppo-kl,ppo-clip $C \
  --train-minutes 1.5 --bodies table1 --out "$OUT/learners-table1"
# 11. Beyond the paper, level 0, PPO (CLIP), three seeds: the goal block and the search bonus,
#     and the ablations (docs/RESULTS.md, "Beyond the paper").
L0="--levels 0 --rewards facing --algos ppo-clip --seeds 1,2,3 --episodes 10000 --train 7500 --bodies reference --jobs 1"
"$EXPLORER" experiment $L0 --obs pos,vel,goal,track,time --search-bonus 2 --out "$OUT/ours/l0-goal-b2"
"$EXPLORER" experiment $L0 --obs pos,vel,target,track,time --search-bonus 2 --out "$OUT/ours/l0-tt-b2"
"$EXPLORER" experiment $L0 --obs pos,vel,goal,track,time --out "$OUT/ours/l0-goal-b0"
"$EXPLORER" experiment $L0 --obs paper --out "$OUT/ours/l0-paper"
# 12. The same agent at every level, 8 minutes of training per cell, reference and Table 1 bodies.
O="--rewards facing --algos ppo-clip --seeds 1 --episodes 10000 --train 7500 --jobs 1 --train-minutes 8 --obs pos,vel,goal,track,time --search-bonus 2"
"$EXPLORER" experiment --levels 1,2,3 --bodies reference $O --out "$OUT/ours/l123-goal-b2"
"$EXPLORER" experiment --levels 0,1,2,3 --bodies table1 $O --out "$OUT/ours/table1-goal-b2"
# 13. Combined folders (one Table 3 and Figures 7–8 each) from cells of the same protocol
#     (seed 1's stream of 10,000 games, 7,500 | 2,500). combine DEST JSON SRC_CELL_GLOB...
combine() {
  local dest=$1 spec=$2; shift 2
  mkdir -p "$dest/cells"
  for d in "$@"; do
    if [ -f "$d/cell.json" ]; then
      mkdir -p "$dest/cells/$(basename "$d")"
      cp "$d"/cell.json "$d"/episodes.csv "$d"/config.json "$dest/cells/$(basename "$d")/"
    fi
  done
  echo "$spec" > "$dest/experiment.json"
  "$EXPLORER" report "$dest"
}
ALL='"algos": ["random", "expert", "ddpg", "sac", "a3c", "ppo-kl", "ppo-clip"], "episodes": 10000, "train": 7500, "preset": "fast", "collision": "swept", "seeds": [1], "version": "0.1.0"'
# R′, reference bodies, every player at every level (replaces step 6's folder).
combine "$OUT/table3-reference-all" "{\"levels\": [0, 1, 2, 3], \"rewards\": [\"facing\"], \"bodies\": \"reference\", \"train_minutes\": 30, $ALL}" \
  "$OUT"/table3-reference/cells/* "$OUT"/offpolicy-l123-reference/cells/* \
  "$OUT"/a3c-l23-reference/cells/* "$OUT"/onpolicy-l23-reference/cells/*
# R and R″ at levels 0 and 3, reference bodies.
combine "$OUT/rewards-reference-all" "{\"levels\": [0, 3], \"rewards\": [\"distance\", \"pure\"], \"bodies\": \"reference\", \"train_minutes\": 1.5, $ALL}" \
  "$OUT"/baselines-reference/cells/distance-l[03]-* "$OUT"/baselines-reference/cells/pure-l[03]-* \
  "$OUT"/rewards-reference/cells/*
# R′, Table 1 bodies, every player at every level.
combine "$OUT/table1-all" "{\"levels\": [0, 1, 2, 3], \"rewards\": [\"facing\"], \"bodies\": \"table1\", \"train_minutes\": 1.5, $ALL}" \
  "$OUT"/baselines-table1/cells/* "$OUT"/learners-table1/cells/*
# Ours (goal block + search bonus 2, PPO (CLIP)) beside Random and the Expert, both body presets.
OURS='"algos": ["random", "expert", "ppo-clip"], "episodes": 10000, "train": 7500, "preset": "fast", "collision": "swept", "seeds": [1], "train_minutes": 8, "obs": "pos,vel,goal,track,time", "search_bonus": 2.0, "version": "0.1.0"'
combine "$OUT/ours-reference" "{\"levels\": [0, 1, 2, 3], \"rewards\": [\"facing\"], \"bodies\": \"reference\", $OURS}" \
  "$OUT"/baselines-reference/cells/facing-* "$OUT"/ours/l0-goal-b2/cells/facing-l0-ppo-clip-s1 \
  "$OUT"/ours/l123-goal-b2/cells/*
combine "$OUT/ours-table1" "{\"levels\": [0, 1, 2, 3], \"rewards\": [\"facing\"], \"bodies\": \"table1\", $OURS}" \
  "$OUT"/baselines-table1/cells/* "$OUT"/ours/table1-goal-b2/cells/*
# 14. Longer training, level 0: 20,000 training episodes, then 2,500 test games.
"$EXPLORER" experiment --levels 0 --rewards facing --algos ppo-clip --seeds 1,2,3 --episodes 22500 --train 20000 \
  --bodies reference --jobs 1 --obs pos,vel,goal,track,time --search-bonus 2 --out "$OUT/ours/l0-goal-b2-20k"
# 15. Level 2 with a per-second discount (0.97^0.2 ≈ 0.994) for the goal + bonus agent.
"$EXPLORER" experiment --levels 2 --rewards facing --algos ppo-clip --seeds 1 --episodes 10000 --train 7500 \
  --jobs 1 --train-minutes 8 --obs pos,vel,goal,track,time --search-bonus 2 --set gamma=0.994 \
  --bodies reference --out "$OUT/ours/l2-goal-b2-g994"
# 16. Seeds 2 and 3 for the goal + bonus agent at level 1 (reference) and level 0 (Table 1).
O23="--rewards facing --algos ppo-clip --seeds 2,3 --episodes 10000 --train 7500 --jobs 1 --train-minutes 8 --obs pos,vel,goal,track,time --search-bonus 2"
"$EXPLORER" experiment --levels 1 --bodies reference $O23 --out "$OUT/ours/l1-goal-b2-s23"
"$EXPLORER" experiment --levels 0 --bodies table1 $O23 --out "$OUT/ours/table1-l0-goal-b2-s23"
