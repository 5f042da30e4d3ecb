//! `cargo bench -p explorer-learn --bench gemm`: the two matrix-multiply candidates for the
//! host networks (docs/PERFORMANCE.md, "The matrix kernel"), on the products the learners
//! run: [`explorer_learn::host::gemm`] (the `gemm` crate with its AVX-512 kernels, the one
//! kept) against `matrixmultiply`'s `sgemm` (the kernel before it), one thread, best of five
//! rounds. `C (m × n) = A B` with `A` or `B` read transposed as in the backward pass.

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
    let (rsa, csa) = if a_t {
        (1, m as isize)
    } else {
        (k as isize, 1)
    };
    let (rsb, csb) = if b_t {
        (1, k as isize)
    } else {
        (n as isize, 1)
    };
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

/// Seconds per call of `f`, best of five rounds of `reps` calls.
fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..5)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed().as_secs_f64() / reps as f64
        })
        .fold(f64::INFINITY, f64::min)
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
        "| product | m × k × n | operands | host::gemm GFLOP/s | matrixmultiply GFLOP/s | ratio |"
    );
    println!("|---|---|---|---:|---:|---:|");
    for (what, m, k, n, a_t, b_t) in shapes {
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 7 % 13) as f32 - 6.0) * 0.1)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 5 % 11) as f32 - 5.0) * 0.1)
            .collect();
        let mut c = vec![0.0f32; m * n];
        let flop = 2.0 * (m * k * n) as f64;
        let reps = ((1e9 / flop) as usize).clamp(10, 100_000);
        let host = time(reps, || {
            explorer_learn::host::gemm(m, k, n, &a, a_t, &b, b_t, 0.0, &mut c)
        });
        let mm = time(reps, || {
            matrixmultiply_gemm(m, k, n, &a, a_t, &b, b_t, &mut c)
        });
        let t = |x: bool| if x { "ᵀ" } else { "" };
        println!(
            "| {what} | {m} × {k} × {n} | A{} B{} | {:.1} | {:.1} | {:.2} |",
            t(a_t),
            t(b_t),
            flop / host / 1e9,
            flop / mm / 1e9,
            mm / host
        );
    }
}
