//! `cargo bench -p explorer-learn --bench gemm`: the two matrix-multiply candidates for the
//! host networks (docs/PERFORMANCE.md, "The matrix kernel"), on the products the learners
//! run: [`explorer_learn::host::gemm`] (the `gemm` crate with its AVX-512 kernels, the one
//! kept) on one thread and on two (it splits products of `host::PARALLEL_MACS` and more)
//! against `matrixmultiply`'s `sgemm` (the kernel before it) on one thread, best of 15
//! rounds with the three taking turns. `C (m × n) = A B` with `A` or `B` read transposed as in the backward pass.

use explorer_learn::host::operand_strides;
use std::time::Instant;

/// `C ← A B` with `matrixmultiply` (the replaced kernel), the strides as in `host::gemm`.
#[allow(clippy::too_many_arguments)]
fn matrixmultiply_gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    c: &mut [f32],
) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    let (rsa, csa) = operand_strides(m, k, a_t);
    let (rsb, csb) = operand_strides(k, n, b_t);
    // SAFETY: the assert keeps every index inside its slice for these strides.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            0.0,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// Seconds per call of each kernel of `fs`, the best of [`ROUNDS`] rounds of `reps` calls, the
/// candidates taking turns within each round (so a slow spell of this shared machine
/// touches all of them, and the best round of each is a quiet one).
/// Each of `fs` makes `n` calls of its kernel when called with `n`.
fn time(reps: usize, fs: &mut [&mut dyn FnMut(usize)]) -> Vec<f64> {
    let mut best = vec![f64::INFINITY; fs.len()];
    for f in fs.iter_mut() {
        f(1);
    }
    for _ in 0..ROUNDS {
        for (f, b) in fs.iter_mut().zip(&mut best) {
            let t = Instant::now();
            f(reps);
            *b = b.min(t.elapsed().as_secs_f64() / reps as f64);
        }
    }
    best
}

/// Rounds of [`time`].
const ROUNDS: usize = 15;

/// A rayon pool of `threads` threads.
fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
}

fn main() {
    // (what, m, k, n, Aᵀ, Bᵀ)
    let shapes = [
        ("Table-2 layer forward", 128, 520, 1024, false, false),
        ("Table-2 ∂W = Aᵀ ∂Z", 520, 128, 1024, true, false),
        ("Table-2 ∂A = ∂Z Wᵀ", 128, 1024, 520, false, true),
        ("Table-2 critic output", 128, 1024, 1, false, false),
        ("fast first layer", 128, 11, 64, false, false),
        ("fast hidden layer", 128, 64, 64, false, false),
        ("fast ∂W", 64, 128, 64, true, false),
        ("fast ∂A", 128, 64, 64, false, true),
        ("fast critic output", 128, 64, 1, false, false),
        ("PPO minibatch hidden", 256, 64, 64, false, false),
    ];
    println!(
        "| product | m × k × n | operands | host::gemm, 1 thread | host::gemm, 2 threads \
         | matrixmultiply, 1 thread | 1-thread ratio |"
    );
    println!("|---|---|---|---:|---:|---:|---:|");
    let (one, two) = (pool(1), pool(2));
    for (what, m, k, n, a_t, b_t) in shapes {
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 7 % 13) as f32 - 6.0) * 0.1)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 5 % 11) as f32 - 5.0) * 0.1)
            .collect();
        let mut c = vec![0.0f32; m * n];
        let flop = 2.0 * (m * k * n) as f64;
        let reps = ((1e8 / flop) as usize).clamp(5, 20_000);
        let (c1, c2, c3) = (&mut c.clone(), &mut c.clone(), &mut c);
        // Each batch of calls runs inside its pool (one hand-over per batch, not per call).
        let gemm_on = |pool: &rayon::ThreadPool, c: &mut [f32], calls: usize| {
            pool.install(|| {
                for _ in 0..calls {
                    explorer_learn::host::gemm(m, k, n, &a, a_t, &b, b_t, 0.0, c);
                }
            })
        };
        let secs = time(
            reps,
            &mut [
                &mut |calls| gemm_on(&one, c1, calls),
                &mut |calls| gemm_on(&two, c2, calls),
                &mut |calls| {
                    for _ in 0..calls {
                        matrixmultiply_gemm(m, k, n, &a, a_t, &b, b_t, c3);
                    }
                },
            ],
        );
        let (host1, host2, mm) = (secs[0], secs[1], secs[2]);
        let t = |x: bool| if x { "ᵀ" } else { "" };
        println!(
            "| {what} | {m} × {k} × {n} | A{} B{} | {:.1} | {:.1} | {:.1} | {:.2} |",
            t(a_t),
            t(b_t),
            flop / host1 / 1e9,
            flop / host2 / 1e9,
            flop / mm / 1e9,
            mm / host1
        );
    }
}
