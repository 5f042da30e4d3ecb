#!/usr/bin/env python3
"""Learning curve of an `explorer train` run: per block of episodes, the win and track
rates, the smoothed MAR (mean of the per-episode MAR, Eq. 23; the paper smooths over
blocks of zeta_e = 40 episodes) and the wall time at the block's end, as a Markdown table.

usage: curve.py RUN_DIR [BLOCK]   (BLOCK defaults to 250 episodes)
"""
import csv
import sys

run = sys.argv[1]
block = int(sys.argv[2]) if len(sys.argv) > 2 else 250
rows = list(csv.DictReader(open(f"{run}/metrics.csv")))
print("| episodes | WR % | TR % | MAR (block mean) | mean BHA | env steps | wall min |")
print("|---|---:|---:|---:|---:|---:|---:|")
for start in range(0, len(rows), block):
    b = rows[start:start + block]
    n = len(b)
    wr = 100 * sum(r["outcome"] == "win" for r in b) / n
    tr = 100 * sum(r["outcome"] == "track" for r in b) / n
    mar = sum(float(r["mar"]) for r in b) / n
    bha = sum(float(r["bha"]) for r in b) / n
    end = b[-1]
    print(f"| {start + 1}–{start + n} | {wr:.1f} | {tr:.1f} | {mar:.3f} | {bha:.3f} | "
          f"{end['total_steps']} | {float(end['wall_s']) / 60:.1f} |")
