//! `cargo bench -p explorer-nn --bench gemm`: the matrix kernel of the host networks
//! (docs/PERFORMANCE.md, "The matrix kernel"), on the products the learners run:
//! [`explorer_nn::matmul::gemm`] (ours, one summation order on every CPU; the kernel
//! the CPU selects) on one thread and on two (it splits products of `PARALLEL_MACS` and
//! more), against the kernels it replaced on one thread: the `gemm` crate (AVX-512 or AVX2
//! kernels chosen by CPU, its blocking by cache size) and `matrixmultiply`'s `sgemm`, best
//! of 15 rounds with the four taking turns. `C (m × n) = A B` with `A` or `B` read
//! transposed as in the backward pass.

use std::time::Instant;

/// One product of the bench: `C (m × n) = A B`, `A` (`B`) read transposed when `a_t` (`b_t`).
#[derive(Clone, Copy)]
struct Shape {
    m: usize,
    k: usize,
    n: usize,
    a_t: bool,
    b_t: bool,
}

impl Shape {
    /// The (row, column) strides of `A` and of `B`, after checking that the slices hold the
    /// operands (row-major, or stored as the transpose).
    fn strides(&self, a: &[f32], b: &[f32], c: &[f32]) -> [isize; 4] {
        let (m, k, n) = (self.m, self.k, self.n);
        assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
        let of = |rows: usize, cols: usize, t: bool| {
            if t {
                (1, rows as isize)
            } else {
                (cols as isize, 1)
            }
        };
        let ((rsa, csa), (rsb, csb)) = (of(m, k, self.a_t), of(k, n, self.b_t));
        [rsa, csa, rsb, csb]
    }
}

/// `C ← A B` with the `gemm` crate on one thread.
fn gemm_crate(s: Shape, a: &[f32], b: &[f32], c: &mut [f32]) {
    let [rsa, csa, rsb, csb] = s.strides(a, b, c);
    // SAFETY: `strides` checked that every index is inside its slice for these strides, and
    // C's strides (n, 1) do not alias.
    unsafe {
        gemm::gemm(
            s.m,
            s.n,
            s.k,
            c.as_mut_ptr(),
            1,
            s.n as isize,
            false,
            a.as_ptr(),
            csa,
            rsa,
            b.as_ptr(),
            csb,
            rsb,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `C ← A B` with `matrixmultiply` (the kernel before the `gemm` crate).
fn matrixmultiply_gemm(s: Shape, a: &[f32], b: &[f32], c: &mut [f32]) {
    let [rsa, csa, rsb, csb] = s.strides(a, b, c);
    // SAFETY: `strides` checked that every index is inside its slice for these strides.
    unsafe {
        matrixmultiply::sgemm(
            s.m,
            s.k,
            s.n,
            1.0,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            0.0,
            c.as_mut_ptr(),
            s.n as isize,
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
        ("grid LSTM step", 10, 128, 512, false, false),
        ("grid LSTM step ∂H = ∂A Wᵀ", 10, 512, 128, false, true),
        ("grid place cells", 2010, 512, 256, false, false),
        ("grid ∂g = ∂Z Wᵀ", 2010, 256, 512, false, true),
        ("grid ∂W = gᵀ ∂Z", 512, 2010, 256, true, false),
        ("grid ∂W_hh = Hᵀ ∂A", 128, 2010, 512, true, false),
    ];
    println!(
        "| product | m × k × n | operands | ours ({}), 1 thread | ours, 2 threads \
         | `gemm` crate, 1 thread | matrixmultiply, 1 thread | ours / `gemm` |",
        explorer_nn::matmul::selected().name()
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|");
    let (one, two) = (pool(1), pool(2));
    for (what, m, k, n, a_t, b_t) in shapes {
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 7 % 13) as f32 - 6.0) * 0.1)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 5 % 11) as f32 - 5.0) * 0.1)
            .collect();
        let mut c = vec![0.0f32; m * n];
        let shape = Shape { m, k, n, a_t, b_t };
        let flop = 2.0 * (m * k * n) as f64;
        let reps = ((1e8 / flop) as usize).clamp(5, 20_000);
        let (c1, c2, c3, c4) = (&mut c.clone(), &mut c.clone(), &mut c.clone(), &mut c);
        // Each batch of calls runs inside its pool (one hand-over per batch, not per call).
        let gemm_on = |pool: &rayon::ThreadPool, c: &mut [f32], calls: usize| {
            pool.install(|| {
                for _ in 0..calls {
                    explorer_nn::matmul::gemm(m, k, n, &a, a_t, &b, b_t, 0.0, c);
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
                        gemm_crate(shape, &a, &b, c3);
                    }
                },
                &mut |calls| {
                    for _ in 0..calls {
                        matrixmultiply_gemm(shape, &a, &b, c4);
                    }
                },
            ],
        );
        let (host1, host2, crate1, mm) = (secs[0], secs[1], secs[2], secs[3]);
        let t = |x: bool| if x { "ᵀ" } else { "" };
        println!(
            "| {what} | {m} × {k} × {n} | A{} B{} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} |",
            t(a_t),
            t(b_t),
            flop / host1 / 1e9,
            flop / host2 / 1e9,
            flop / crate1 / 1e9,
            flop / mm / 1e9,
            crate1 / host1
        );
    }
}
