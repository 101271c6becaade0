//! Adam (PyTorch's update rule) with its moments held here, so they can be checkpointed and a
//! resumed run continues bit-identically; and global gradient-norm clipping.
//!
//! The parameters are moved into one contiguous buffer (each parameter becomes a view of it), so
//! a step is one plain-Rust loop over that buffer and its moments instead of a dozen libtorch
//! operations per parameter: with the small networks of continuous control, libtorch's
//! per-operation overhead, not arithmetic, is what an update costs.

use tch::{Kind, Tensor};

use jointppo_policy::widest;

/// Adam over a fixed, ordered list of parameters.
pub struct Adam {
    params: Vec<Tensor>,
    /// All parameters, concatenated in order; `params` are views of it.
    flat_params: Tensor,
    /// The moments over the whole buffer.
    flat_m: Tensor,
    flat_v: Tensor,
    /// First and second moment estimates, one view per parameter (for checkpoints).
    pub m: Vec<Tensor>,
    /// Second moment estimates, one view per parameter.
    pub v: Vec<Tensor>,
    /// Number of steps taken.
    pub step: u64,
    /// Adam's `eps`, added to the second moment's square root.
    pub eps: f64,
    beta1: f64,
    beta2: f64,
}

/// Views of `flat` shaped like `like`, in order.
fn views_of(flat: &Tensor, like: &[Tensor]) -> Vec<Tensor> {
    let mut offset = 0;
    like.iter()
        .map(|p| {
            let n = p.numel() as i64;
            let view = flat.narrow(0, offset, n).view(p.size().as_slice());
            offset += n;
            view
        })
        .collect()
}

impl Adam {
    /// Takes over `params`: their values move into one buffer that they then view.
    pub fn new(params: Vec<Tensor>, eps: f64) -> Self {
        let _guard = tch::no_grad_guard();
        let flat_params = if params.is_empty() {
            Tensor::zeros([0], (Kind::Float, tch::Device::Cpu))
        } else {
            Tensor::cat(
                &params
                    .iter()
                    .map(|p| p.detach().reshape(-1))
                    .collect::<Vec<_>>(),
                0,
            )
        };
        for (p, view) in params.iter().zip(views_of(&flat_params, &params)) {
            p.shallow_clone().set_data(&view);
        }
        let flat_m = flat_params.zeros_like();
        let flat_v = flat_params.zeros_like();
        Adam {
            m: views_of(&flat_m, &params),
            v: views_of(&flat_v, &params),
            flat_m,
            flat_v,
            flat_params,
            params,
            step: 0,
            eps,
            beta1: 0.9,
            beta2: 0.999,
        }
    }

    /// Zeroes the parameters' gradients.
    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.detach_().zero_();
            }
        }
    }

    /// The gradients of all parameters, concatenated (zeros where a parameter has none).
    fn flat_grad(&self) -> Vec<f32> {
        let mut flat = Vec::with_capacity(self.flat_params.numel());
        for p in &self.params {
            let g = p.grad();
            if g.defined() {
                flat.extend_from_slice(f32_slice(&g.contiguous()));
            } else {
                flat.resize(flat.len() + p.numel(), 0.0);
            }
        }
        flat
    }

    /// A copy of the parameters, the moments and the step count, to [`Adam::restore`] after an
    /// update that could not finish.
    pub fn snapshot(&self) -> AdamSnapshot {
        AdamSnapshot {
            params: f32_slice(&self.flat_params).to_vec(),
            m: f32_slice(&self.flat_m).to_vec(),
            v: f32_slice(&self.flat_v).to_vec(),
            step: self.step,
        }
    }

    /// Puts back what [`Adam::snapshot`] copied (the parameters included).
    pub fn restore(&mut self, snapshot: &AdamSnapshot) {
        // SAFETY: the buffers are only written through `&mut self`, which this call holds.
        unsafe {
            f32_slice_mut(&mut self.flat_params).copy_from_slice(&snapshot.params);
            f32_slice_mut(&mut self.flat_m).copy_from_slice(&snapshot.m);
            f32_slice_mut(&mut self.flat_v).copy_from_slice(&snapshot.v);
        }
        self.step = snapshot.step;
    }

    /// One step with learning rate `lr` after the gradients were scaled so their global L2
    /// norm is at most `max_norm` (no clipping if infinite); returns the norm before scaling.
    /// A gradient that is not finite is refused (nothing is changed) and its norm returned as
    /// the error.
    pub fn clipped_step(&mut self, lr: f64, max_norm: f64) -> Result<f64, f64> {
        let g = self.flat_grad();
        self.clipped_step_with(&g, lr, max_norm)
    }

    /// The parameters, concatenated in order: what a flat gradient is laid out as.
    pub fn params(&self) -> &[f32] {
        f32_slice(&self.flat_params)
    }

    /// [`Adam::clipped_step`] with the gradient `g` laid out as [`Adam::params`] (computed
    /// outside libtorch) instead of the tensors' own.
    pub fn clipped_step_with(&mut self, g: &[f32], lr: f64, max_norm: f64) -> Result<f64, f64> {
        assert_eq!(g.len(), self.flat_params.numel(), "the flat gradient");
        let norm = sum_of_squares(g).sqrt();
        if !norm.is_finite() {
            return Err(norm);
        }
        let scale = (max_norm / (norm + 1e-6)).min(1.0) as f32;
        // Saturating: a checkpoint may hold any count, and past 2^31 steps both corrections
        // are 1 to f64 precision, so the exponent is held there rather than wrapped.
        self.step = self.step.saturating_add(1);
        let t = self.step.min(i32::MAX as u64) as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        let rule = Rule {
            scale,
            b1: self.beta1 as f32,
            b2: self.beta2 as f32,
            step_size: (lr / bc1) as f32,
            bc2_sqrt: bc2.sqrt() as f32,
            eps: self.eps as f32,
        };
        // SAFETY: the parameters are views of `flat_params`; nothing reads them while
        // `&mut self` holds this step.
        let (p, m, v) = unsafe {
            (
                f32_slice_mut(&mut self.flat_params),
                f32_slice_mut(&mut self.flat_m),
                f32_slice_mut(&mut self.flat_v),
            )
        };
        adam_update(p, m, v, g, rule);
        Ok(norm)
    }
}

/// The constants of one step of [`adam_update`].
#[derive(Clone, Copy)]
struct Rule {
    /// What the gradient is multiplied by first (the clipping).
    scale: f32,
    b1: f32,
    b2: f32,
    /// The learning rate over the first moment's bias correction.
    step_size: f32,
    /// The square root of the second moment's bias correction.
    bc2_sqrt: f32,
    eps: f32,
}

widest! {
    /// PyTorch's Adam step of every parameter `p` with moments `m`, `v` and gradient `g`.
    fn adam_update(p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], r: Rule) {
        for (((p, m), v), &g) in p.iter_mut().zip(m).zip(v).zip(g) {
            let g = g * r.scale;
            *m = *m * r.b1 + g * (1.0 - r.b1);
            *v = *v * r.b2 + g * g * (1.0 - r.b2);
            *p -= r.step_size * *m / (v.sqrt() / r.bc2_sqrt + r.eps);
        }
    }
}

widest! {
    /// `sum(g^2)` in f64, in eight independent lanes so that it vectorises.
    fn sum_of_squares(g: &[f32]) -> f64 {
        let mut lanes = [0f64; 8];
        let chunks = g.chunks_exact(8);
        let tail: f64 = chunks.remainder().iter().map(|&x| x as f64 * x as f64).sum();
        for chunk in chunks {
            for (lane, &x) in lanes.iter_mut().zip(chunk) {
                *lane += x as f64 * x as f64;
            }
        }
        lanes.iter().sum::<f64>() + tail
    }
}

/// What [`Adam::snapshot`] copies.
pub struct AdamSnapshot {
    params: Vec<f32>,
    m: Vec<f32>,
    v: Vec<f32>,
    step: u64,
}

/// The values of a contiguous f32 CPU tensor.
fn f32_slice(t: &Tensor) -> &[f32] {
    assert!(t.kind() == Kind::Float && t.is_contiguous());
    // SAFETY: a contiguous f32 tensor holds `numel` floats at `data_ptr`, alive as long as `t`.
    unsafe { std::slice::from_raw_parts(t.data_ptr() as *const f32, t.numel()) }
}

/// The values of a contiguous f32 CPU tensor, writable.
///
/// # Safety
/// Nothing else may read or write `t`'s storage (views of it included) while the slice lives.
unsafe fn f32_slice_mut(t: &mut Tensor) -> &mut [f32] {
    assert!(t.kind() == Kind::Float && t.is_contiguous());
    unsafe { std::slice::from_raw_parts_mut(t.data_ptr() as *mut f32, t.numel()) }
}
