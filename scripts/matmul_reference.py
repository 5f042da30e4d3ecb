#!/usr/bin/env python3
"""GFLOP/s of numpy's and PyTorch's float32 matrix product on the products of
`cargo bench -p explorer-learn --bench gemm`, one thread, best of 15 rounds, to set beside
our kernel's figures (docs/PERFORMANCE.md). Needs numpy and torch:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 python3 scripts/matmul_reference.py
"""
import time

import numpy as np

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # numpy alone still runs
    torch = None

SHAPES = [
    ("Table-2 layer forward", 128, 520, 1024, False, False),
    ("Table-2 ∂W = Aᵀ ∂Z", 520, 128, 1024, True, False),
    ("Table-2 ∂A = ∂Z Wᵀ", 128, 1024, 520, False, True),
    ("Table-2 critic output", 128, 1024, 1, False, False),
    ("fast first layer", 128, 11, 64, False, False),
    ("fast hidden layer", 128, 64, 64, False, False),
    ("fast ∂W", 64, 128, 64, True, False),
    ("fast ∂A", 128, 64, 64, False, True),
    ("fast critic output", 128, 64, 1, False, False),
    ("PPO minibatch hidden", 256, 64, 64, False, False),
    ("grid LSTM step", 10, 128, 512, False, False),
    ("grid LSTM step ∂H = ∂A Wᵀ", 10, 512, 128, False, True),
    ("grid place cells", 2010, 512, 256, False, False),
    ("grid ∂g = ∂Z Wᵀ", 2010, 256, 512, False, True),
    ("grid ∂W = gᵀ ∂Z", 512, 2010, 256, True, False),
    ("grid ∂W_hh = Hᵀ ∂A", 128, 2010, 512, True, False),
]


def best_seconds(f, reps, rounds=15):
    f()
    best = float("inf")
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(reps):
            f()
        best = min(best, (time.perf_counter() - t) / reps)
    return best


def main():
    print("| product | m × k × n | operands | numpy | PyTorch |")
    print("|---|---|---|---:|---:|")
    rng = np.random.default_rng(0)
    for what, m, k, n, a_t, b_t in SHAPES:
        a = rng.uniform(-1, 1, (k, m) if a_t else (m, k)).astype(np.float32)
        b = rng.uniform(-1, 1, (n, k) if b_t else (k, n)).astype(np.float32)
        av, bv = (a.T if a_t else a), (b.T if b_t else b)
        c = np.empty((m, n), np.float32)
        flop = 2.0 * m * k * n
        reps = int(min(max(1e8 / flop, 5), 20000))
        np_s = best_seconds(lambda: np.matmul(av, bv, out=c), reps)
        cells = [f"{flop / np_s / 1e9:.1f}"]
        if torch is not None:
            ta, tb = torch.from_numpy(a), torch.from_numpy(b)
            ta, tb = (ta.T if a_t else ta), (tb.T if b_t else tb)
            tc = torch.empty((m, n))
            t_s = best_seconds(lambda: torch.matmul(ta, tb, out=tc), reps)
            cells.append(f"{flop / t_s / 1e9:.1f}")
        else:
            cells.append("—")
        t = lambda x: "ᵀ" if x else ""
        print(f"| {what} | {m} × {k} × {n} | A{t(a_t)} B{t(b_t)} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
