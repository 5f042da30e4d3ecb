//! The matrix product every network of the project runs on, with **one summation order on
//! every CPU**: `C[i, j] = β·C[i, j] + Σ_p A[i, p]·B[p, j]`, where the sum is one chain of
//! fused multiply-adds in the order `p = 0, 1, …, k − 1` starting from zero,
//! `acc ← fma(A[i, p], B[p, j], acc)`, and the result is `acc` (β = 0, `C` not read) or
//! `fma(β, C[i, j], acc)`.
//!
//! Every path computes exactly that, so the bits do not depend on which path the CPU
//! selects, on the number of threads, or on the operands' layout:
//! - **AVX2 + FMA** (x86-64 CPUs since 2013–2015): register tiles of 6 rows × 16 columns
//!   (12 accumulators of 8 lanes; 1 × 64 and 2 × 32 for products of one or two rows), the
//!   lanes over the columns `j`, never over `p`, so each element's chain stays whole (`k` is
//!   not split). `A` is read in place (copied into row panels for very long chains); `B`
//!   in place, or copied into panels of contiguous columns when it is wide, or transposed
//!   (in 8 × 8 register blocks) when it is stored transposed — unless `C` has so few rows
//!   that `Cᵀ = B Aᵀ` is cheaper. Products of at most 4 columns with a
//!   row-major `A` (a critic's value, a policy's mean) put the lanes over 8 rows of `C`
//!   instead, from a copy of `A`'s rows transposed in registers; other narrow products
//!   (`n < 16`) are computed transposed, `Cᵀ = Bᵀ Aᵀ`. The chains are the same.
//! - **AVX-512** (`avx512f`, with AVX2 and FMA): the AVX2 kernel, whose tiles of products of
//!   more than two rows and at least 32 columns are 8 rows × 32 columns of 16-lane vectors
//!   (16 chains of 16 lanes per step of `p`). Products of one or two rows and
//!   the narrow ones keep the AVX2 tiles: they are bound by the chains' latency or would
//!   waste lanes. On a Zen 5 EPYC this doubles the rate of most products
//!   (docs/PERFORMANCE.md).
//! - **scalar**: the same chains one element column at a time (`f32::mul_add`, a correctly
//!   rounded fused multiply-add on any CPU; compiled with the FMA instruction where the CPU
//!   has it).
//!
//! Products of at least [`PARALLEL_MACS`] multiply-adds split their row blocks over the
//! current rayon pool's threads.
//!
//! The environment variable `EXPLORER_KERNEL` forces a path (`scalar`, `avx2`, `avx512`; unset or
//! `auto`: the fastest the CPU has), for the test that compares their bits on a recorded
//! training. The `gemm` crate, which this replaced, picks kernels and blockings of the sum
//! by CPU and cache size, so a run's bits differed between an AVX2 and an AVX-512 machine
//! (docs/DECISIONS.md).

use std::sync::OnceLock;

/// The size (multiply-adds, `m·k·n`) from which [`gemm`] uses every thread of the pool.
pub const PARALLEL_MACS: usize = 1 << 22;

/// A way of computing the product (module docs); every one gives the same bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Plain loops of `f32::mul_add`.
    Scalar,
    /// Register tiles of AVX2 + FMA vectors (module docs).
    Avx2,
    /// The AVX2 kernel with tiles of 16-lane AVX-512 vectors for products of more than
    /// two rows (module docs).
    Avx512,
}

impl Kernel {
    /// Every kernel this CPU can run, the scalar one first.
    pub fn available() -> Vec<Kernel> {
        let mut v = vec![Kernel::Scalar];
        if avx2_fma() {
            v.push(Kernel::Avx2);
            if avx512f() {
                v.push(Kernel::Avx512);
            }
        }
        v
    }

    /// The name `EXPLORER_KERNEL` takes.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }
}

fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn avx512f() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn fma_instruction() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The kernel [`gemm`] uses: `EXPLORER_KERNEL` if set to one this CPU has, else the
/// fastest. A value it cannot honour is reported once on standard error.
pub fn selected() -> Kernel {
    static SELECTED: OnceLock<Kernel> = OnceLock::new();
    *SELECTED.get_or_init(|| {
        let best = *Kernel::available().last().expect("scalar is always there");
        match std::env::var("EXPLORER_KERNEL").as_deref() {
            Err(_) | Ok("") | Ok("auto") => best,
            Ok(name) => match Kernel::available().into_iter().find(|k| k.name() == name) {
                Some(k) => k,
                None => {
                    eprintln!(
                        "warning: EXPLORER_KERNEL={name} is not a kernel this CPU runs \
                         ({}, or auto); using {} (the bits are the same)",
                        Kernel::available()
                            .iter()
                            .map(|k| k.name())
                            .collect::<Vec<_>>()
                            .join(", "),
                        best.name()
                    );
                    best
                }
            },
        }
    })
}

/// `C ← A B + β C` for row-major `A` (`m × k`, or `k × m` read transposed when `a_t`), `B`
/// (`k × n`, or `n × k` read transposed when `b_t`) and `C` (`m × n`), with the kernel
/// [`selected`]; with `β = 0` `C` is overwritten, not read. The summation order is the
/// module's, whatever the kernel, thread count or layout.
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    beta: f32,
    c: &mut [f32],
) {
    gemm_with(selected(), m, k, n, a, a_t, b, b_t, beta, c);
}

/// [`gemm`] with a given kernel (which must be one of [`Kernel::available`]).
#[allow(clippy::too_many_arguments)]
pub fn gemm_with(
    kernel: Kernel,
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    beta: f32,
    c: &mut [f32],
) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        // Empty chains: every element is its finish from zero.
        c[..m * n]
            .iter_mut()
            .for_each(|x| *x = finish(beta, *x, 0.0));
        return;
    }
    let a = View {
        data: a,
        rows: m,
        cols: k,
        transposed: a_t,
    };
    let b = View {
        data: b,
        rows: k,
        cols: n,
        transposed: b_t,
    };
    match kernel {
        Kernel::Scalar => {
            if fma_instruction() {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the CPU has the FMA instruction, checked just above.
                unsafe {
                    scalar_fma(a, b, beta, c)
                };
                #[cfg(not(target_arch = "x86_64"))]
                scalar(a, b, beta, c);
            } else {
                scalar(a, b, beta, c);
            }
        }
        Kernel::Avx2 => {
            assert!(avx2_fma(), "the AVX2 kernel needs AVX2 and FMA");
            #[cfg(target_arch = "x86_64")]
            avx2::gemm(a, b, beta, c, false);
        }
        Kernel::Avx512 => {
            assert!(
                avx2_fma() && avx512f(),
                "the AVX-512 kernel needs AVX2, FMA and AVX-512F"
            );
            #[cfg(target_arch = "x86_64")]
            avx2::gemm(a, b, beta, c, true);
        }
    }
}

/// A row-major operand, or the transpose of one: element `(i, j)` of a `rows × cols` matrix.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    transposed: bool,
}

impl View<'_> {
    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> f32 {
        if self.transposed {
            self.data[j * self.rows + i]
        } else {
            self.data[i * self.cols + j]
        }
    }

    /// The transposed matrix (`cols × rows`) over the same data.
    fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            transposed: !self.transposed,
            ..self
        }
    }
}

/// The final step of an element: `acc` or `fma(β, c, acc)`.
#[inline(always)]
fn finish(beta: f32, c: f32, acc: f32) -> f32 {
    if beta == 0.0 {
        acc
    } else {
        beta.mul_add(c, acc)
    }
}

/// The scalar kernel: for each row, the chains of all its columns advance together over `p`
/// (each element's chain in the module's order).
#[inline(always)]
fn scalar_body(a: View<'_>, b: View<'_>, beta: f32, c: &mut [f32]) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    let mut acc = vec![0.0f32; n];
    for i in 0..m {
        acc.fill(0.0);
        for p in 0..k {
            let x = a.at(i, p);
            for (j, s) in acc.iter_mut().enumerate() {
                *s = x.mul_add(b.at(p, j), *s);
            }
        }
        for (cij, &s) in c[i * n..(i + 1) * n].iter_mut().zip(&acc) {
            *cij = finish(beta, *cij, s);
        }
    }
}

fn scalar(a: View<'_>, b: View<'_>, beta: f32, c: &mut [f32]) {
    scalar_body(a, b, beta, c);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn scalar_fma(a: View<'_>, b: View<'_>, beta: f32, c: &mut [f32]) {
    scalar_body(a, b, beta, c);
}

/// The AVX2 + FMA kernel (module docs).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{PARALLEL_MACS, View, finish};
    use rayon::prelude::*;
    use std::arch::x86_64::*;
    use std::cell::RefCell;

    /// Rows of the register tile of products with more than two rows.
    const MR: usize = 6;
    /// Rows of the AVX-512 register tile (16 accumulators of 16 lanes).
    const MR512: usize = 8;

    /// `B`s wider than this many columns are copied into panels, in products of at least
    /// [`PACK_ROWS`] rows (fewer rows do not repay the copy: the grid LSTM's 10-row steps).
    const PACK_ABOVE: usize = 128;
    /// See [`PACK_ABOVE`].
    const PACK_ROWS: usize = 32;

    thread_local! {
        /// The calling thread's buffers: a transposed `B`, `B`'s copied (zero-padded) panels,
    /// `A`'s copied row panels.
        static SCRATCH: RefCell<[Vec<f32>; 3]> =
            const { RefCell::new([Vec::new(), Vec::new(), Vec::new()]) };
    }

    /// Where the product goes: element `(i, j)` of the `rows × cols` result at
    /// `ptr[i·rs + j·cs]`.
    #[derive(Clone, Copy)]
    struct Out {
        ptr: *mut f32,
        rs: usize,
        cs: usize,
        rows: usize,
        cols: usize,
    }

    // SAFETY: the row blocks that threads write through an `Out` are disjoint.
    unsafe impl Send for Out {}
    unsafe impl Sync for Out {}

    /// `C ← A B + β C`: products of at most 4 columns with a row-major `A` by [`narrow`];
    /// other narrow ones (`n < 16`, `m > n`), and those of a transposed `B` and fewer than
    /// 16 rows, as `Cᵀ = Bᵀ Aᵀ`; the rest directly.
    /// With `wide`, the tiles of products of more than two rows are of AVX-512 vectors.
    pub(super) fn gemm(a: View<'_>, b: View<'_>, beta: f32, c: &mut [f32], wide: bool) {
        let (m, n) = (a.rows, b.cols);
        // Taken out while in use, so that a product that rayon starts on this thread while
        // it waits for a parallel one packs into fresh buffers.
        let [mut dense, mut edge, mut rows] = SCRATCH.with_borrow_mut(std::mem::take);
        let ptr = c.as_mut_ptr();
        if n <= 4 && m >= 8 && !a.transposed {
            // SAFETY: reached only where the CPU has AVX2 and FMA.
            unsafe {
                match n {
                    1 => narrow::<1, 4>(a, b, beta, c, &mut dense),
                    2 => narrow::<2, 4>(a, b, beta, c, &mut dense),
                    3 => narrow::<3, 2>(a, b, beta, c, &mut dense),
                    _ => narrow::<4, 2>(a, b, beta, c, &mut dense),
                }
            }
        } else if (n < 16 && m > n) || (b.transposed && m < 16 && m < n) {
            // Narrow, or a transposed `B` and a few rows of `C` (the grid
            // LSTM's `∂A Wᵀ` of 10 rows): transposing `A` costs less than transposing `B`.
            let out = Out {
                ptr,
                rs: 1,
                cs: n,
                rows: n,
                cols: m,
            };
            run(
                b.t(),
                a.t(),
                beta,
                out,
                wide,
                &mut dense,
                &mut edge,
                &mut rows,
            );
        } else {
            let out = Out {
                ptr,
                rs: n,
                cs: 1,
                rows: m,
                cols: n,
            };
            run(a, b, beta, out, wide, &mut dense, &mut edge, &mut rows);
        }
        SCRATCH.with_borrow_mut(|s| *s = [dense, edge, rows]);
    }

    /// `out ← A B + β out` with `B` made row-major (transposed into `dense` if need be),
    /// its last partial panel zero-padded into `edge`, and the tiles run over row blocks
    /// (on the pool's threads for big products); with `wide`, products of more than two rows
    /// run on tiles of AVX-512 vectors.
    #[allow(clippy::too_many_arguments)]
    fn run(
        a: View<'_>,
        b: View<'_>,
        beta: f32,
        out: Out,
        wide: bool,
        dense: &mut Vec<f32>,
        edge: &mut Vec<f32>,
        a_panels: &mut Vec<f32>,
    ) {
        let (m, k, n) = (a.rows, a.cols, b.cols);
        let b_rows = row_major(b, dense);
        let shape = TileShape::of(m, n, wide);
        // Wide `B`s are copied into panels of `width` contiguous columns when enough rows
        // reuse them (their rows lie 4 KiB and more apart, where a panel's reads would share
        // cache sets); other `B`s are read in place and only the last partial panel is
        // copied, zero-padded.
        let packed = n > PACK_ABOVE && m >= PACK_ROWS;
        let full = if packed { 0 } else { n / shape.width };
        copy_panels(b_rows, k, n, shape.width, full, edge);
        // A transposed `A` with long chains (the grid network's ∂W over 2,010 states) is
        // copied into row panels (`rows` values per step
        // of `p`, contiguous), so that a tile reads 24 bytes per step instead of a line.
        let pack_a = a.transposed && k >= 1024 && m >= 2 * shape.rows_per_block;
        if pack_a {
            copy_row_panels(a, shape.rows_per_block, a_panels);
        }
        let row_blocks = RowBlocks {
            a,
            pack_a,
            a_panels: &a_panels[..],
            b_rows,
            edge: &edge[..],
            full,
            shape,
            n,
            beta,
            out,
        };
        let blocks = m.div_ceil(shape.rows_per_block);
        if m * k * n >= PARALLEL_MACS && rayon::current_num_threads() > 1 && out.cs == 1 {
            (0..blocks)
                .into_par_iter()
                .for_each(|blk| row_blocks.run(blk));
        } else {
            (0..blocks).for_each(|blk| row_blocks.run(blk));
        }
        debug_assert!(out.rows == m && out.cols == n);
    }

    /// `B`'s `k × n` values row-major: `B` itself, or its transpose written into `dense`
    /// (grown, never cleared, as every element is written).
    fn row_major<'a>(b: View<'a>, dense: &'a mut Vec<f32>) -> &'a [f32] {
        let (k, n) = (b.rows, b.cols);
        if b.transposed {
            // Every element is written: grow the buffer without clearing it.
            if dense.len() < k * n {
                dense.resize(k * n, 0.0);
            }
            // SAFETY: `run`, the only caller, is reached only where the CPU has AVX2 and FMA.
            unsafe { transpose(b.data, n, k, dense) };
            &dense[..k * n]
        } else {
            b.data
        }
    }

    /// The register tile of a product of `m` rows and `n` columns.
    #[derive(Clone, Copy)]
    struct TileShape {
        /// Vectors per tile row.
        v: usize,
        /// Lanes per vector: 16 on AVX-512 tiles, else 8.
        lanes: usize,
        /// Columns per tile, `lanes · v`: the width of a panel of `B`.
        width: usize,
        /// Rows per tile: the row block a tile covers.
        rows_per_block: usize,
    }

    impl TileShape {
        /// The tile of an `m × n` product, of AVX-512 vectors where `wide` allows them.
        fn of(m: usize, n: usize, wide: bool) -> Self {
            // Vectors of 8 columns per tile row (16 on AVX-512 tiles): wide tiles for one or
            // two rows, so that enough independent chains are in flight. One or two rows (a
            // policy's action) are bound by the chains' latency, not the vectors' width, and
            // fewer than 32 columns would waste lanes: they keep 8 lanes.
            let v = match m {
                1 => 8,
                2 => 4,
                _ => 2,
            };
            let lanes = if wide && m > 2 && n >= 32 { 16 } else { 8 };
            let rows_per_block = if m <= 2 {
                m
            } else if lanes == 16 {
                MR512
            } else {
                MR
            };
            Self {
                v,
                lanes,
                width: lanes * v,
                rows_per_block,
            }
        }
    }

    /// Copies the panels of `width` columns of the row-major `k × n` matrix `b_rows` from
    /// panel `full` on (the last one zero-padded) into `edge`, each panel's `k` rows
    /// contiguous; the first `full` panels are read in place.
    fn copy_panels(
        b_rows: &[f32],
        k: usize,
        n: usize,
        width: usize,
        full: usize,
        edge: &mut Vec<f32>,
    ) {
        let panels = n.div_ceil(width);
        if full < panels {
            edge.clear();
            edge.resize((panels - full) * k * width, 0.0);
            for (q, panel) in edge.chunks_exact_mut(k * width).enumerate() {
                let j0 = (full + q) * width;
                let w = width.min(n - j0);
                for p in 0..k {
                    panel[p * width..p * width + w]
                        .copy_from_slice(&b_rows[p * n + j0..p * n + j0 + w]);
                }
            }
        }
    }

    /// Copies the transposed `A` (`m × k`, stored `k × m`) into `a_panels`: one panel per
    /// block of `rows_per_block` rows, holding the block's values for each step of `p` in
    /// turn, contiguous.
    fn copy_row_panels(a: View<'_>, rows_per_block: usize, a_panels: &mut Vec<f32>) {
        let (m, k) = (a.rows, a.cols);
        if a_panels.len() < m * k {
            a_panels.resize(m * k, 0.0);
        }
        for p in 0..k {
            let src = &a.data[p * m..(p + 1) * m];
            for (blk, chunk) in src.chunks(rows_per_block).enumerate() {
                let at = blk * rows_per_block * k + p * chunk.len();
                a_panels[at..at + chunk.len()].copy_from_slice(chunk);
            }
        }
    }

    /// The operands of [`run`]'s tiles, prepared: `A` (read in place, or from its row
    /// panels when `pack_a`), `B` row-major with its copied panels from panel `full` on in
    /// `edge`, and where the `n` columns of the result go.
    struct RowBlocks<'a> {
        a: View<'a>,
        pack_a: bool,
        a_panels: &'a [f32],
        b_rows: &'a [f32],
        edge: &'a [f32],
        full: usize,
        shape: TileShape,
        n: usize,
        beta: f32,
        out: Out,
    }

    impl RowBlocks<'_> {
        /// Runs the tiles of row block `blk` over every panel of `B`.
        #[inline]
        fn run(&self, blk: usize) {
            let (a, shape, n) = (self.a, self.shape, self.n);
            let (m, k) = (a.rows, a.cols);
            let (width, full) = (shape.width, self.full);
            let i0 = blk * shape.rows_per_block;
            let rows = shape.rows_per_block.min(m - i0);
            let (a_ptr, a_rs, a_cs) = if self.pack_a {
                (self.a_panels[i0 * k..].as_ptr(), 1, rows)
            } else if a.transposed {
                (a.data[i0..].as_ptr(), 1, m)
            } else {
                (a.data[i0 * k..].as_ptr(), k, 1)
            };
            for q in 0..n.div_ceil(width) {
                let j0 = q * width;
                let (bp, stride) = if q < full {
                    (self.b_rows[j0..].as_ptr(), n)
                } else {
                    (self.edge[(q - full) * k * width..].as_ptr(), width)
                };
                let t = Tile {
                    k,
                    a: a_ptr,
                    a_rs,
                    a_cs,
                    b: bp,
                    b_stride: stride,
                    beta: self.beta,
                    out: self.out,
                    i0,
                    j0,
                    cols: width.min(n - j0),
                };
                // SAFETY: the CPU has AVX2 and FMA (`run` is reached only there), and
                // AVX-512F where `lanes` is 16 (`wide`: the AVX-512 kernel); `a` holds rows
                // i0.. of A with these strides, `b` k rows of `width` columns at `stride`,
                // and `out` the result rows i0..i0 + rows.
                unsafe {
                    if shape.lanes == 16 {
                        t.run512(rows)
                    } else {
                        t.run(rows, shape.v)
                    }
                };
            }
        }
    }

    /// One tile's operands: rows `i0..` of `A` (element `(r, p)` at `a[r·a_rs + p·a_cs]`),
    /// `k` rows of `B`'s panel from column `j0` (`b[p·b_stride + col]`), `cols` of whose
    /// columns are in the result.
    struct Tile {
        k: usize,
        a: *const f32,
        a_rs: usize,
        a_cs: usize,
        b: *const f32,
        b_stride: usize,
        beta: f32,
        out: Out,
        i0: usize,
        j0: usize,
        cols: usize,
    }

    impl Tile {
        /// The tile of `rows` rows and `v` vectors of 8 columns.
        #[target_feature(enable = "avx2,fma")]
        unsafe fn run(&self, rows: usize, v: usize) {
            // SAFETY (every arm): as `run`'s caller states.
            unsafe {
                match (rows, v) {
                    (1, 8) => self.tile::<1, 8>(),
                    (2, 4) => self.tile::<2, 4>(),
                    (6, _) => self.tile::<6, 2>(),
                    (5, _) => self.tile::<5, 2>(),
                    (4, _) => self.tile::<4, 2>(),
                    (3, _) => self.tile::<3, 2>(),
                    (2, _) => self.tile::<2, 2>(),
                    _ => self.tile::<1, 2>(),
                }
            }
        }

        /// `R × 8V` accumulators, each advanced by one fused multiply-add per step of `p`,
        /// then finished into the result (whole vectors where the row's `8V` columns are
        /// contiguous and all in it).
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        unsafe fn tile<const R: usize, const V: usize>(&self) {
            let mut acc = [[_mm256_setzero_ps(); V]; R];
            for p in 0..self.k {
                // SAFETY: p < k: inside the operands (`run`'s caller).
                unsafe {
                    let row = self.b.add(p * self.b_stride);
                    let mut bv = [_mm256_setzero_ps(); V];
                    for (h, x) in bv.iter_mut().enumerate() {
                        *x = _mm256_loadu_ps(row.add(8 * h));
                    }
                    let ap = self.a.add(p * self.a_cs);
                    for (r, acc) in acc.iter_mut().enumerate() {
                        let x = _mm256_broadcast_ss(&*ap.add(r * self.a_rs));
                        for (s, &y) in acc.iter_mut().zip(&bv) {
                            *s = _mm256_fmadd_ps(x, y, *s);
                        }
                    }
                }
            }
            let o = self.out;
            let vb = _mm256_set1_ps(self.beta);
            for (r, acc) in acc.iter().enumerate() {
                // SAFETY: row i0 + r and columns j0.. are inside the result.
                unsafe {
                    let base = o.ptr.add((self.i0 + r) * o.rs + self.j0 * o.cs);
                    if o.cs == 1 && self.cols == 8 * V {
                        for (h, &s) in acc.iter().enumerate() {
                            let ptr = base.add(8 * h);
                            let y = if self.beta == 0.0 {
                                s
                            } else {
                                _mm256_fmadd_ps(vb, _mm256_loadu_ps(ptr), s)
                            };
                            _mm256_storeu_ps(ptr, y);
                        }
                    } else {
                        let mut t = [[0.0f32; 8]; V];
                        for (h, &s) in acc.iter().enumerate() {
                            _mm256_storeu_ps(t[h].as_mut_ptr(), s);
                        }
                        for (col, &s) in t.iter().flatten().take(self.cols).enumerate() {
                            let e = base.add(col * o.cs);
                            *e = finish(self.beta, *e, s);
                        }
                    }
                }
            }
        }

        /// The tile of `rows` (at most [`MR512`]) rows and two AVX-512 vectors of 16 columns.
        #[target_feature(enable = "avx512f")]
        unsafe fn run512(&self, rows: usize) {
            // SAFETY (every arm): as `run`'s caller states.
            unsafe {
                match rows {
                    8 => self.tile512::<8, 2>(),
                    7 => self.tile512::<7, 2>(),
                    6 => self.tile512::<6, 2>(),
                    5 => self.tile512::<5, 2>(),
                    4 => self.tile512::<4, 2>(),
                    3 => self.tile512::<3, 2>(),
                    2 => self.tile512::<2, 2>(),
                    _ => self.tile512::<1, 2>(),
                }
            }
        }

        /// [`Tile::tile`] with 16-lane vectors: the same chains, one fused multiply-add per
        /// element and step of `p`.
        #[target_feature(enable = "avx512f")]
        #[inline]
        unsafe fn tile512<const R: usize, const V: usize>(&self) {
            let mut acc = [[_mm512_setzero_ps(); V]; R];
            for p in 0..self.k {
                // SAFETY: p < k: inside the operands (`run`'s caller).
                unsafe {
                    let row = self.b.add(p * self.b_stride);
                    let mut bv = [_mm512_setzero_ps(); V];
                    for (h, x) in bv.iter_mut().enumerate() {
                        *x = _mm512_loadu_ps(row.add(16 * h));
                    }
                    let ap = self.a.add(p * self.a_cs);
                    for (r, acc) in acc.iter_mut().enumerate() {
                        let x = _mm512_set1_ps(*ap.add(r * self.a_rs));
                        for (s, &y) in acc.iter_mut().zip(&bv) {
                            *s = _mm512_fmadd_ps(x, y, *s);
                        }
                    }
                }
            }
            let o = self.out;
            let vb = _mm512_set1_ps(self.beta);
            for (r, acc) in acc.iter().enumerate() {
                // SAFETY: row i0 + r and columns j0.. are inside the result.
                unsafe {
                    let base = o.ptr.add((self.i0 + r) * o.rs + self.j0 * o.cs);
                    if o.cs == 1 && self.cols == 16 * V {
                        for (h, &s) in acc.iter().enumerate() {
                            let ptr = base.add(16 * h);
                            let y = if self.beta == 0.0 {
                                s
                            } else {
                                _mm512_fmadd_ps(vb, _mm512_loadu_ps(ptr), s)
                            };
                            _mm512_storeu_ps(ptr, y);
                        }
                    } else {
                        let mut t = [[0.0f32; 16]; V];
                        for (h, &s) in acc.iter().enumerate() {
                            _mm512_storeu_ps(t[h].as_mut_ptr(), s);
                        }
                        for (col, &s) in t.iter().flatten().take(self.cols).enumerate() {
                            let e = base.add(col * o.cs);
                            *e = finish(self.beta, *e, s);
                        }
                    }
                }
            }
        }
    }

    /// A product with `N ≤ 4` columns and a row-major `A` (a critic's value, a policy's
    /// mean): the lanes run over 8 rows of `C`, `G` blocks of 8 rows at a time (independent
    /// chains in flight). The group's rows of `A` are first copied transposed into `buf`
    /// (8 × 8 blocks transposed in registers), so that the chains read their columns in
    /// the order of `p` from contiguous memory. Rows past the last whole block of 8 run as
    /// scalar chains.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn narrow<const N: usize, const G: usize>(
        a: View<'_>,
        b: View<'_>,
        beta: f32,
        c: &mut [f32],
        buf: &mut Vec<f32>,
    ) {
        let (m, k) = (a.rows, a.cols);
        assert!(!a.transposed && b.cols == N && a.data.len() >= m * k && c.len() >= m * N);
        let k8 = k / 8 * 8;
        let blocks = m / 8;
        buf.clear();
        buf.resize(k * 8 * G, 0.0);
        let mut blk = 0;
        while blk < blocks {
            let g = G.min(blocks - blk);
            let lanes = 8 * g;
            for h in 0..g {
                let i0 = (blk + h) * 8;
                for p0 in (0..k8).step_by(8) {
                    // SAFETY: rows i0..i0 + 8 < m and columns p0..p0 + 8 ≤ k of A; the
                    // stores land in rows p0..p0 + 8 of `buf` (k × lanes).
                    unsafe {
                        let cols = block_columns(a.data.as_ptr().add(i0 * k + p0), k);
                        for (x, &col) in cols.iter().enumerate() {
                            _mm256_storeu_ps(buf.as_mut_ptr().add((p0 + x) * lanes + 8 * h), col);
                        }
                    }
                }
                for p in k8..k {
                    for r in 0..8 {
                        buf[p * lanes + 8 * h + r] = a.data[(i0 + r) * k + p];
                    }
                }
            }
            let mut acc = [[_mm256_setzero_ps(); N]; G];
            for p in 0..k {
                let y: [__m256; N] = std::array::from_fn(|j| _mm256_set1_ps(b.at(p, j)));
                for (h, acc) in acc.iter_mut().enumerate().take(g) {
                    // SAFETY: row p of `buf` holds `lanes` values.
                    let col = unsafe { _mm256_loadu_ps(buf.as_ptr().add(p * lanes + 8 * h)) };
                    for (s, &y) in acc.iter_mut().zip(&y) {
                        *s = _mm256_fmadd_ps(col, y, *s);
                    }
                }
            }
            for (h, acc) in acc.iter().enumerate().take(g) {
                let i0 = (blk + h) * 8;
                for (j, &s) in acc.iter().enumerate() {
                    let mut t = [0.0f32; 8];
                    // SAFETY: `t` holds 8 values.
                    unsafe { _mm256_storeu_ps(t.as_mut_ptr(), s) };
                    for (r, &v) in t.iter().enumerate() {
                        let e = &mut c[(i0 + r) * N + j];
                        *e = finish(beta, *e, v);
                    }
                }
            }
            blk += g;
        }
        for i in blocks * 8..m {
            for j in 0..N {
                let mut s = 0.0f32;
                for p in 0..k {
                    s = a.data[i * k + p].mul_add(b.at(p, j), s);
                }
                let e = &mut c[i * N + j];
                *e = finish(beta, *e, s);
            }
        }
    }

    /// The 8 columns of the 8 × 8 block at `s` (rows `stride` apart), transposed in
    /// registers: element `r` of vector `x` is row `r`, column `x`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn block_columns(s: *const f32, stride: usize) -> [__m256; 8] {
        // SAFETY: the caller's block is inside its matrix.
        let r: [__m256; 8] = std::array::from_fn(|x| unsafe { _mm256_loadu_ps(s.add(x * stride)) });
        let t0 = _mm256_unpacklo_ps(r[0], r[1]);
        let t1 = _mm256_unpackhi_ps(r[0], r[1]);
        let t2 = _mm256_unpacklo_ps(r[2], r[3]);
        let t3 = _mm256_unpackhi_ps(r[2], r[3]);
        let t4 = _mm256_unpacklo_ps(r[4], r[5]);
        let t5 = _mm256_unpackhi_ps(r[4], r[5]);
        let t6 = _mm256_unpacklo_ps(r[6], r[7]);
        let t7 = _mm256_unpackhi_ps(r[6], r[7]);
        let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
        let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
        let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
        let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
        let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
        let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
        let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
        let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
        [
            _mm256_permute2f128_ps::<0x20>(u0, u4),
            _mm256_permute2f128_ps::<0x20>(u1, u5),
            _mm256_permute2f128_ps::<0x20>(u2, u6),
            _mm256_permute2f128_ps::<0x20>(u3, u7),
            _mm256_permute2f128_ps::<0x31>(u0, u4),
            _mm256_permute2f128_ps::<0x31>(u1, u5),
            _mm256_permute2f128_ps::<0x31>(u2, u6),
            _mm256_permute2f128_ps::<0x31>(u3, u7),
        ]
    }

    /// `dst (cols × rows) ← srcᵀ` for a row-major `src` (`rows × cols`), in 8 × 8 blocks
    /// transposed in registers.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
        assert!(src.len() >= rows * cols && dst.len() >= rows * cols);
        let (r8, c8) = (rows / 8 * 8, cols / 8 * 8);
        for i in (0..r8).step_by(8) {
            for j in (0..c8).step_by(8) {
                // SAFETY: rows i..i + 8 and columns j..j + 8 are inside both (asserted).
                unsafe {
                    let out = block_columns(src.as_ptr().add(i * cols + j), cols);
                    let d = dst.as_mut_ptr().add(j * rows + i);
                    for (x, &v) in out.iter().enumerate() {
                        _mm256_storeu_ps(d.add(x * rows), v);
                    }
                }
            }
            for j in c8..cols {
                for x in i..i + 8 {
                    dst[j * rows + x] = src[x * cols + j];
                }
            }
        }
        for x in r8..rows {
            for j in 0..cols {
                dst[j * rows + x] = src[x * cols + j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The module's order written as plainly as possible.
    fn reference(m: usize, k: usize, n: usize, a: View, b: View, beta: f32, c: &mut [f32]) {
        for i in 0..m {
            for j in 0..n {
                let mut acc = 0.0f32;
                for p in 0..k {
                    acc = a.at(i, p).mul_add(b.at(p, j), acc);
                }
                c[i * n + j] = finish(beta, c[i * n + j], acc);
            }
        }
    }

    /// Every kernel gives the reference's bits on shapes around the tile's edges, in every
    /// layout, with β = 0 and β ≠ 0, on one thread and on two.
    #[test]
    fn every_kernel_gives_the_same_bits_as_the_plain_chain() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let shapes = [
            (1, 1, 1),
            (7, 3, 17),
            (6, 9, 16),
            (13, 64, 2),
            (64, 128, 1),
            (9, 64, 128),
            (128, 9, 64),
            (33, 17, 47),
            (5, 0, 4),
            (128, 520, 64),
            (37, 20, 3),
            (21, 9, 4),
            (40, 33, 40),
            (10, 130, 97),
            (15, 7, 33),
            (11, 40, 64),
            (30, 1100, 36),
        ];
        for (m, k, n) in shapes {
            for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
                for beta in [0.0f32, 1.0, 0.5] {
                    let a: Vec<f32> = (0..m * k).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let b: Vec<f32> = (0..k * n).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let c0: Vec<f32> = (0..m * n).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let va = View {
                        data: &a,
                        rows: m,
                        cols: k,
                        transposed: a_t,
                    };
                    let vb = View {
                        data: &b,
                        rows: k,
                        cols: n,
                        transposed: b_t,
                    };
                    let mut want = c0.clone();
                    reference(m, k, n, va, vb, beta, &mut want);
                    for kernel in Kernel::available() {
                        for threads in [1, 2] {
                            let mut got = c0.clone();
                            crate::with_threads(threads, || {
                                gemm_with(kernel, m, k, n, &a, a_t, &b, b_t, beta, &mut got)
                            });
                            assert!(
                                got.iter()
                                    .zip(&want)
                                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                                "{kernel:?} {m}×{k}×{n} a_t={a_t} b_t={b_t} β={beta} \
                                 on {threads} threads differs from the plain chain"
                            );
                        }
                    }
                }
            }
        }
    }

    /// With β = 0, `C`'s old values (here NaN) are not read.
    #[test]
    fn beta_zero_overwrites() {
        for kernel in Kernel::available() {
            let mut c = vec![f32::NAN; 6];
            gemm_with(
                kernel,
                2,
                1,
                3,
                &[1.0, 2.0],
                false,
                &[1.0, 2.0, 3.0],
                false,
                0.0,
                &mut c,
            );
            assert_eq!(c, vec![1.0, 2.0, 3.0, 2.0, 4.0, 6.0], "{kernel:?}");
        }
    }
}
