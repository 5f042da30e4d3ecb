//! The numerics of the Explorer framework, one copy of each piece, used by every learner of
//! `explorer-learn` and by the grid-cell network of `explorer-grid` (the algorithms keep only
//! their own losses):
//!
//! - [`matmul`]: our matrix kernel — each element of `C = A B (+ β C)` is one fused
//!   multiply-add chain over the summed index in increasing order, on the scalar path and the
//!   AVX2 + FMA path alike, so a run's bits do not depend on the CPU or the thread count;
//! - [`host`]: multilayer perceptrons as plain `f32` buffers with written-out forward and
//!   backward passes, Adam over such buffers, and the vectorised `tanh`;
//! - [`gru`]: the recurrent policy's GRU with backpropagation through time;
//! - [`lstm`]: the grid-cell network's LSTM with backpropagation through time;
//! - [`init`]: the activations and the seeded initialisers (PyTorch's uniform, orthogonal);
//! - [`dist`]: the policy heads (diagonal Gaussian, tanh-squashed Gaussian);
//! - [`optim`]: RMSProp with statistics shared between workers, gradient-norm clipping, a
//!   scalar Adam;
//! - [`tensors`]: named tensors and their checksummed safetensors files;
//! - [`gradcheck`]: central finite differences in `f64`, which every backward pass above is
//!   tested against.
#![deny(missing_docs)]

pub mod dist;
pub mod gradcheck;
pub mod gru;
pub mod host;
pub mod init;
pub mod lstm;
pub mod matmul;
pub mod optim;
pub mod tensors;

/// Errors of the numerics: a tensor file that cannot be read or written, or whose contents
/// are not what the network expects.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
    /// A tensor is missing, of another shape, or the file is malformed or damaged; the
    /// message names it.
    #[error("{0}")]
    Tensors(String),
}

impl NnError {
    /// An [`NnError::Io`] for `path`.
    pub fn io(path: &std::path::Path, cause: std::io::Error) -> Self {
        NnError::Io {
            path: path.display().to_string(),
            cause,
        }
    }
}

/// Runs `f` in a rayon pool of `threads` threads (the tests' way to check that products give
/// the same bits on any number of threads).
#[cfg(test)]
pub(crate) fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool")
        .install(f)
}
