//! A gated recurrent unit (Cho et al. 2014, PyTorch's form) on the host, with
//! backpropagation through time over a batch of sequences: the memory a recurrent policy
//! learns (issue 13), beside the engineered `search` / `goal` observation blocks.
//!
//! With input `x_t`, previous state `h`, and gates in the order r, z, n:
//! `r = σ(x W_r + b_r + h U_r + c_r)`, `z = σ(x W_z + b_z + h U_z + c_z)`,
//! `n = tanh(x W_n + b_n + r ⊙ (h U_n + c_n))`, `h' = (1 − z) ⊙ n + z ⊙ h`.
//! Parameters (names for checkpoints): `gru.wx [in, 3H]`, `gru.bx [1, 3H]`, `gru.wh [H, 3H]`,
//! `gru.bh [1, 3H]`, initialised `U(−1/√H, 1/√H)` as PyTorch's `nn.GRU`.
//!
//! Sequences are stored time-major: step `t` of the `b` sequences is rows `t·b .. (t+1)·b`.
//! Padding after a sequence's end is harmless: it comes after every valid step, so it cannot
//! change them, and a zero gradient there contributes nothing.

use crate::NnError;
use crate::host::{HostMlp, Tape, gemm, take_shaped};
use crate::init::{Activation, Init};
use crate::tensors::TensorMap;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A GRU layer (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct HostGru {
    input: usize,
    hidden: usize,
    /// `wx, bx, wh, bh`.
    params: Vec<Vec<f32>>,
}

/// What the backward pass needs of a forward pass over `steps × batch` rows.
#[derive(Clone, Debug, Default)]
pub struct GruTape {
    steps: usize,
    batch: usize,
    x: Vec<f32>,
    /// States `h_0 … h_T`, `(T + 1) × batch × H`.
    h: Vec<f32>,
    /// Gates `r, z, n` and `h U_n + c_n`, each `T × batch × H`.
    r: Vec<f32>,
    z: Vec<f32>,
    n: Vec<f32>,
    hn: Vec<f32>,
}

impl GruTape {
    /// The outputs `h_1 … h_T`, `T × batch × H` (time-major).
    pub fn outputs(&self, hidden: usize) -> &[f32] {
        &self.h[self.batch * hidden..]
    }
}

/// The logistic function, `½ (1 + tanh(x/2))` with the host `tanh`.
fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * crate::host::tanh(0.5 * x)
}

impl HostGru {
    /// A new layer drawn from `rng`.
    pub fn new(input: usize, hidden: usize, rng: &mut ChaCha8Rng) -> Self {
        let bound = 1.0 / (hidden as f32).sqrt();
        let mut draw =
            |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-bound..bound)).collect() };
        let params = vec![
            draw(input * 3 * hidden),
            draw(3 * hidden),
            draw(hidden * 3 * hidden),
            draw(3 * hidden),
        ];
        Self {
            input,
            hidden,
            params,
        }
    }

    /// State width `H`.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// The parameters `wx, bx, wh, bh`.
    pub fn params(&self) -> &[Vec<f32>] {
        &self.params
    }

    /// The parameters, mutably (for optimisers).
    pub fn params_mut(&mut self) -> &mut [Vec<f32>] {
        &mut self.params
    }

    /// Parameter names.
    pub fn param_names(&self) -> Vec<String> {
        ["gru.wx", "gru.bx", "gru.wh", "gru.bh"]
            .map(String::from)
            .to_vec()
    }

    /// Parameter shapes.
    pub fn shapes(&self) -> Vec<[usize; 2]> {
        let g = 3 * self.hidden;
        vec![[self.input, g], [1, g], [self.hidden, g], [1, g]]
    }

    /// Zero gradients shaped like the parameters.
    pub fn zero_grads(&self) -> Vec<Vec<f32>> {
        self.params.iter().map(|p| vec![0.0; p.len()]).collect()
    }

    /// One step for `batch` rows: `x [batch, in]`, `h [batch, H]` → the new state in `h`.
    pub fn step(&self, x: &[f32], h: &mut [f32], batch: usize) {
        let mut tape = GruTape::default();
        self.forward(x, h, 1, batch, &mut tape);
        h.copy_from_slice(tape.outputs(self.hidden));
    }

    /// The forward pass over `steps` steps of `batch` sequences (`x` time-major,
    /// `steps × batch × in`) from states `h0 [batch, H]`, kept in `tape`.
    pub fn forward(&self, x: &[f32], h0: &[f32], steps: usize, batch: usize, tape: &mut GruTape) {
        let (hd, g) = (self.hidden, 3 * self.hidden);
        assert_eq!(
            x.len(),
            steps * batch * self.input,
            "x is not steps × batch × in"
        );
        assert_eq!(h0.len(), batch * hd, "h0 is not batch × H");
        tape.steps = steps;
        tape.batch = batch;
        tape.x.clear();
        tape.x.extend_from_slice(x);
        tape.h.clear();
        tape.h.extend_from_slice(h0);
        tape.h.resize((steps + 1) * batch * hd, 0.0);
        for v in [&mut tape.r, &mut tape.z, &mut tape.n, &mut tape.hn] {
            v.clear();
            v.resize(steps * batch * hd, 0.0);
        }
        let [wx, bx, wh, bh] = [
            &self.params[0],
            &self.params[1],
            &self.params[2],
            &self.params[3],
        ];
        // All input products at once: GX = X Wx + bx, (steps·batch) × 3H.
        let rows = steps * batch;
        let mut gx = vec![0.0f32; rows * g];
        for row in gx.chunks_exact_mut(g) {
            row.copy_from_slice(bx);
        }
        gemm(rows, self.input, g, x, false, wx, false, 1.0, &mut gx);
        let mut gh = vec![0.0f32; batch * g];
        for t in 0..steps {
            for row in gh.chunks_exact_mut(g) {
                row.copy_from_slice(bh);
            }
            let (prev, next) = tape.h.split_at_mut((t + 1) * batch * hd);
            let h = &prev[t * batch * hd..];
            gemm(batch, hd, g, h, false, wh, false, 1.0, &mut gh);
            let out = &mut next[..batch * hd];
            for b in 0..batch {
                let gxr = &gx[(t * batch + b) * g..(t * batch + b + 1) * g];
                let ghr = &gh[b * g..(b + 1) * g];
                let k = (t * batch + b) * hd;
                for j in 0..hd {
                    let r = sigmoid(gxr[j] + ghr[j]);
                    let z = sigmoid(gxr[hd + j] + ghr[hd + j]);
                    let hn = ghr[2 * hd + j];
                    let n = crate::host::tanh(gxr[2 * hd + j] + r * hn);
                    tape.r[k + j] = r;
                    tape.z[k + j] = z;
                    tape.n[k + j] = n;
                    tape.hn[k + j] = hn;
                    out[b * hd + j] = (1.0 - z) * n + z * h[b * hd + j];
                }
            }
        }
    }

    /// Backpropagation through time of the last [`HostGru::forward`]: with `d_out = ∂L/∂h_t`
    /// for `t = 1 … T` (time-major, as [`GruTape::outputs`]) writes `∂L/∂θ` into `grads`
    /// (overwritten) and returns `∂L/∂x` (time-major). The initial states get no gradient
    /// (they are stored values).
    pub fn backward(&self, tape: &GruTape, d_out: &[f32], grads: &mut [Vec<f32>]) -> Vec<f32> {
        let (hd, g) = (self.hidden, 3 * self.hidden);
        let (steps, batch) = (tape.steps, tape.batch);
        assert_eq!(
            d_out.len(),
            steps * batch * hd,
            "d_out is not steps × batch × H"
        );
        let rows = steps * batch;
        // ∂ of the gate pre-activations: from x (GX) and from h (GH), rows × 3H.
        let mut dgx = vec![0.0f32; rows * g];
        let mut dgh = vec![0.0f32; rows * g];
        let mut dh = vec![0.0f32; batch * hd];
        let wh = &self.params[2];
        for t in (0..steps).rev() {
            for (d, o) in dh
                .iter_mut()
                .zip(&d_out[t * batch * hd..(t + 1) * batch * hd])
            {
                *d += o;
            }
            let mut dh_prev = vec![0.0f32; batch * hd];
            let step_rows = t * batch * g..(t + 1) * batch * g;
            self.gate_gradients(
                tape,
                t,
                &dh,
                &mut dh_prev,
                &mut dgx[step_rows.clone()],
                &mut dgh[step_rows.clone()],
            );
            // dh_prev += dGH_t Whᵀ.
            gemm(
                batch,
                g,
                hd,
                &dgh[step_rows],
                false,
                wh,
                true,
                1.0,
                &mut dh_prev,
            );
            dh = dh_prev;
        }
        self.parameter_gradients(tape, &dgx, &dgh, grads);
        // ∂L/∂x = dGX Wxᵀ.
        let mut dx = vec![0.0f32; rows * self.input];
        gemm(
            rows,
            g,
            self.input,
            &dgx,
            false,
            &self.params[0],
            true,
            0.0,
            &mut dx,
        );
        dx
    }

    /// The derivatives of the gate equations at step `t`, one per line, in the order of
    /// `forward`'s gates: from `dh = ∂L/∂h_{t+1}` of the step's `batch` rows, writes the
    /// gradients of the gate pre-activations from x and from h into `dgx` and `dgh` (the
    /// step's rows, `batch × 3H`), and the direct part `dh ⊙ z` of `∂L/∂h_t` into `dh_prev`
    /// (the part through `h U`, `dGH_t Whᵀ`, is the caller's product).
    #[inline]
    fn gate_gradients(
        &self,
        tape: &GruTape,
        t: usize,
        dh: &[f32],
        dh_prev: &mut [f32],
        dgx: &mut [f32],
        dgh: &mut [f32],
    ) {
        let (hd, g) = (self.hidden, 3 * self.hidden);
        let batch = tape.batch;
        let h_prev = &tape.h[t * batch * hd..(t + 1) * batch * hd];
        for b in 0..batch {
            let k = (t * batch + b) * hd;
            let row = b * g;
            for j in 0..hd {
                let (r, z, n, hn) = (tape.r[k + j], tape.z[k + j], tape.n[k + j], tape.hn[k + j]);
                let d = dh[b * hd + j];
                let dn = d * (1.0 - z);
                let dz = d * (h_prev[b * hd + j] - n);
                dh_prev[b * hd + j] = d * z;
                let da_n = dn * (1.0 - n * n);
                let da_z = dz * z * (1.0 - z);
                let da_r = da_n * hn * r * (1.0 - r);
                dgx[row + j] = da_r;
                dgx[row + hd + j] = da_z;
                dgx[row + 2 * hd + j] = da_n;
                dgh[row + j] = da_r;
                dgh[row + hd + j] = da_z;
                dgh[row + 2 * hd + j] = da_n * r;
            }
        }
    }

    /// The parameter gradients from the gate pre-activations' gradients `dgx` and `dgh` of
    /// every step, into `grads` (overwritten): `dWx = Xᵀ dGX`, `dbx = Σ dGX`, `dWh = Hᵀ dGH`
    /// (H = h_0 … h_{T−1}) and `dbh = Σ dGH`, the sums over the rows in order.
    fn parameter_gradients(
        &self,
        tape: &GruTape,
        dgx: &[f32],
        dgh: &[f32],
        grads: &mut [Vec<f32>],
    ) {
        let (hd, g) = (self.hidden, 3 * self.hidden);
        let rows = tape.steps * tape.batch;
        gemm(
            self.input,
            rows,
            g,
            &tape.x,
            true,
            dgx,
            false,
            0.0,
            &mut grads[0],
        );
        gemm(
            hd,
            rows,
            g,
            &tape.h[..rows * hd],
            true,
            dgh,
            false,
            0.0,
            &mut grads[2],
        );
        for (k, src) in [(1, dgx), (3, dgh)] {
            let db = &mut grads[k];
            db.iter_mut().for_each(|v| *v = 0.0);
            for row in src.chunks_exact(g) {
                db.iter_mut().zip(row).for_each(|(s, &d)| *s += d);
            }
        }
    }

    /// Stores the parameters as `{name}.gru.*`.
    pub fn save(&self, t: &mut TensorMap, name: &str) {
        for ((p, s), data) in self
            .param_names()
            .iter()
            .zip(self.shapes())
            .zip(&self.params)
        {
            t.insert(format!("{name}.{p}"), s.to_vec(), data.clone());
        }
    }

    /// Loads parameters saved by [`HostGru::save`], checking every shape.
    pub fn load(&mut self, t: &mut TensorMap, name: &str) -> Result<(), NnError> {
        let shapes = self.shapes();
        for (i, p) in self.param_names().iter().enumerate() {
            self.params[i] = take_shaped(t, &format!("{name}.{p}"), &shapes[i])?;
        }
        Ok(())
    }
}

/// An MLP on the observation, with the state of a GRU over the episode's observations
/// appended to its input when `gru` is given: the recurrent actor or critic of PPO (a
/// feed-forward one without the GRU). The MLP sees `[x_t, h_t]`, so the recurrent network
/// can do everything the feed-forward one does, and remember.
#[derive(Clone, Debug, PartialEq)]
pub struct RecurrentMlp {
    /// The GRU over the observations (`None`: feed-forward).
    pub gru: Option<HostGru>,
    /// The MLP on `[x_t, h_t]` (or `x_t`).
    pub mlp: HostMlp,
}

/// The tapes of one [`RecurrentMlp::forward`].
#[derive(Clone, Debug, Default)]
pub struct RecurrentTape {
    gru: GruTape,
    mlp: Tape,
    input: Vec<f32>,
}

impl RecurrentTape {
    /// The GRU states `h_0 … h_T` of the last forward pass, `(T + 1) × batch × H`
    /// (time-major; empty for a feed-forward network).
    pub fn states(&self) -> &[f32] {
        &self.gru.h
    }
}

impl RecurrentMlp {
    /// A new network for `obs_dim` inputs and `out` outputs: the MLP (`hidden` widths) drawn
    /// from `rng` first, then the GRU of width `gru` if any.
    pub fn new(
        obs_dim: usize,
        out: usize,
        hidden: &[usize],
        activation: Activation,
        init: Init,
        gru: Option<usize>,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let mut sizes = vec![obs_dim + gru.unwrap_or(0)];
        sizes.extend_from_slice(hidden);
        sizes.push(out);
        let mlp = HostMlp::new(&sizes, activation, init, rng);
        let gru = gru.map(|h| HostGru::new(obs_dim, h, rng));
        Self { gru, mlp }
    }

    /// Width of the recurrent state (0 when feed-forward).
    pub fn state_dim(&self) -> usize {
        self.gru.as_ref().map_or(0, HostGru::hidden)
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.mlp.output_dim()
    }

    fn obs_dim(&self) -> usize {
        self.mlp.input_dim() - self.state_dim()
    }

    /// The forward pass over `steps` steps of `batch` sequences (`x` time-major,
    /// `steps × batch × obs`) from states `h0` (`batch × H`; empty when feed-forward);
    /// returns the outputs `steps × batch × out`.
    pub fn forward<'t>(
        &self,
        x: &[f32],
        h0: &[f32],
        steps: usize,
        batch: usize,
        tape: &'t mut RecurrentTape,
    ) -> &'t [f32] {
        let Some(gru) = &self.gru else {
            return self.mlp.forward(x, steps * batch, &mut tape.mlp);
        };
        gru.forward(x, h0, steps, batch, &mut tape.gru);
        let (od, hd) = (self.obs_dim(), gru.hidden());
        let h = tape.gru.outputs(hd);
        tape.input.clear();
        for (xr, hr) in x.chunks_exact(od).zip(h.chunks_exact(hd)) {
            tape.input.extend_from_slice(xr);
            tape.input.extend_from_slice(hr);
        }
        self.mlp.forward(&tape.input, steps * batch, &mut tape.mlp)
    }

    /// The backward pass of the last forward pass: `d_out = ∂L/∂outputs`; writes the
    /// gradients into `grads` (the MLP's parameters, then the GRU's).
    pub fn backward(&self, tape: &mut RecurrentTape, d_out: &[f32], grads: &mut [Vec<f32>]) {
        let n = self.mlp.params().len();
        let (mlp_grads, gru_grads) = grads.split_at_mut(n);
        let Some(gru) = &self.gru else {
            self.mlp.backward(&mut tape.mlp, d_out, mlp_grads);
            return;
        };
        let d_in = self.mlp.backward_to_input(&mut tape.mlp, d_out, mlp_grads);
        let (od, hd) = (self.obs_dim(), gru.hidden());
        let d_h: Vec<f32> = d_in
            .chunks_exact(od + hd)
            .flat_map(|row| row[od..].iter().copied())
            .collect();
        gru.backward(&tape.gru, &d_h, gru_grads);
    }

    /// One step of `batch` rows (`x [batch, obs]`), advancing the states `h` (`batch × H`)
    /// in place; returns the outputs `[batch, out]`.
    pub fn step(&self, x: &[f32], h: &mut [f32], batch: usize) -> Vec<f32> {
        let mut tape = RecurrentTape::default();
        let out = self.forward(x, h, 1, batch, &mut tape).to_vec();
        if let Some(gru) = &self.gru {
            h.copy_from_slice(tape.gru.outputs(gru.hidden()));
        }
        out
    }

    /// Zero gradients shaped like the parameters (MLP, then GRU).
    pub fn zero_grads(&self) -> Vec<Vec<f32>> {
        let mut g = self.mlp.zero_grads();
        if let Some(gru) = &self.gru {
            g.extend(gru.zero_grads());
        }
        g
    }

    /// The parameters, mutably, in gradient order.
    pub fn params_mut(&mut self) -> Vec<&mut [f32]> {
        let mut p: Vec<&mut [f32]> = self
            .mlp
            .params_mut()
            .iter_mut()
            .map(Vec::as_mut_slice)
            .collect();
        if let Some(gru) = &mut self.gru {
            p.extend(gru.params_mut().iter_mut().map(Vec::as_mut_slice));
        }
        p
    }

    /// Names and shapes of the parameters, in gradient order.
    pub fn layout(&self) -> (Vec<String>, Vec<[usize; 2]>) {
        let mut names = self.mlp.param_names();
        let mut shapes = HostMlp::shapes_of(self.mlp.sizes());
        if let Some(gru) = &self.gru {
            names.extend(gru.param_names());
            shapes.extend(gru.shapes());
        }
        (names, shapes)
    }

    /// Stores the parameters under `name`.
    pub fn save(&self, t: &mut TensorMap, name: &str) {
        self.mlp.save(t, name);
        if let Some(gru) = &self.gru {
            gru.save(t, name);
        }
    }

    /// Loads parameters saved by [`RecurrentMlp::save`], checking every shape.
    pub fn load(&mut self, t: &mut TensorMap, name: &str) -> Result<(), NnError> {
        self.mlp.load(t, name)?;
        if let Some(gru) = &mut self.gru {
            gru.load(t, name)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    use crate::gradcheck::{
        assert_gradients_close, central_differences, concat, mlp_forward, widen, widen1,
    };

    /// The GRU of the module docs in `f64`, from the definitions: the outputs `h_1 … h_T`
    /// (time-major) of `x` from `h0`, with parameters `wx, bx, wh, bh`.
    fn gru64(p: &[Vec<f64>], x: &[f64], h0: &[f64], steps: usize, batch: usize) -> Vec<f64> {
        let hd = h0.len() / batch;
        let input = x.len() / (steps * batch);
        let sigmoid = |v: f64| 1.0 / (1.0 + (-v).exp());
        let mut h = h0.to_vec();
        let mut out = Vec::with_capacity(steps * batch * hd);
        for t in 0..steps {
            let xt = &x[t * batch * input..(t + 1) * batch * input];
            let gx = crate::gradcheck::affine(xt, batch, &p[0], &p[1]);
            let gh = crate::gradcheck::affine(&h, batch, &p[2], &p[3]);
            let mut next = vec![0.0; batch * hd];
            for b in 0..batch {
                for j in 0..hd {
                    let at = |v: &[f64], gate: usize| v[b * 3 * hd + gate * hd + j];
                    let r = sigmoid(at(&gx, 0) + at(&gh, 0));
                    let z = sigmoid(at(&gx, 1) + at(&gh, 1));
                    let n = (at(&gx, 2) + r * at(&gh, 2)).tanh();
                    next[b * hd + j] = (1.0 - z) * n + z * h[b * hd + j];
                }
            }
            out.extend_from_slice(&next);
            h = next;
        }
        out
    }

    /// `L = Σ c ⊙ h_t` over all steps; every gradient (parameters and inputs) against central
    /// differences of the `f64` GRU.
    #[test]
    fn bptt_gradients_match_central_differences() {
        let (input, hidden, steps, batch) = (3, 4, 5, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let gru = HostGru::new(input, hidden, &mut rng);
        let x: Vec<f32> = (0..steps * batch * input)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let h0: Vec<f32> = (0..batch * hidden)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        let c: Vec<f32> = (0..steps * batch * hidden)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let (x64, h64, c64) = (widen1(&x), widen1(&h0), widen1(&c));
        let loss = |p: &[Vec<f64>], x: &[f64]| -> f64 {
            let h = gru64(p, x, &h64, steps, batch);
            h.iter().zip(&c64).map(|(a, b)| a * b).sum()
        };
        let mut tape = GruTape::default();
        gru.forward(&x, &h0, steps, batch, &mut tape);
        let mut grads = gru.zero_grads();
        let dx = gru.backward(&tape, &c, &mut grads);
        let p64 = widen(gru.params());
        let fd = central_differences(&p64, 1e-6, |p| loss(p, &x64));
        assert_gradients_close(&grads, &fd, 1e-4, "gru");
        let fd_x = central_differences(std::slice::from_ref(&x64), 1e-6, |q| loss(&p64, &q[0]));
        assert_gradients_close(&[dx], &fd_x, 1e-4, "gru input");
    }

    /// The recurrent MLP's gradients (through the MLP, into the GRU state, through time)
    /// against central differences of the same network in `f64`.
    #[test]
    fn recurrent_mlp_gradients_match_central_differences() {
        let (od, steps, batch) = (3, 4, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let net = RecurrentMlp::new(
            od,
            2,
            &[5],
            Activation::Tanh,
            Init::Uniform,
            Some(4),
            &mut rng,
        );
        let x: Vec<f32> = (0..steps * batch * od)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let h0: Vec<f32> = (0..batch * 4)
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        let c: Vec<f32> = (0..steps * batch * 2)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let (x64, h64, c64) = (widen1(&x), widen1(&h0), widen1(&c));
        let mlp = &net.mlp;
        let layers = mlp.sizes().len() - 1;
        let loss = |p: &[Vec<f64>]| -> f64 {
            let h = gru64(&p[2 * layers..], &x64, &h64, steps, batch);
            let input = concat(&x64, od, &h, 4);
            let y = mlp_forward(mlp, &p[..2 * layers], &input, steps * batch);
            y.iter().zip(&c64).map(|(a, b)| a * b).sum()
        };
        let mut tape = RecurrentTape::default();
        net.forward(&x, &h0, steps, batch, &mut tape);
        let mut grads = net.zero_grads();
        net.backward(&mut tape, &c, &mut grads);
        let mut p64 = widen(mlp.params());
        p64.extend(widen(net.gru.as_ref().unwrap().params()));
        let fd = central_differences(&p64, 1e-6, loss);
        assert_gradients_close(&grads, &fd, 1e-4, "recurrent mlp");
    }

    /// Stepping one row at a time gives the forward pass over the whole sequence.
    #[test]
    fn stepping_equals_the_sequence_forward_pass() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let gru = HostGru::new(2, 3, &mut rng);
        let x: Vec<f32> = (0..4 * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut tape = GruTape::default();
        gru.forward(&x, &[0.0; 3], 4, 1, &mut tape);
        let mut h = vec![0.0; 3];
        for t in 0..4 {
            gru.step(&x[t * 2..(t + 1) * 2], &mut h, 1);
            assert_eq!(h, &tape.outputs(3)[t * 3..(t + 1) * 3]);
        }
    }
}
