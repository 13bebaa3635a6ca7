//! Adam with the global gradient norm clipped: the one optimizer of imitation and PPO.

use tch::{Kind, Tensor};

/// Adam's first-moment decay.
const BETA1: f64 = 0.9;
/// Adam's second-moment decay.
const BETA2: f64 = 0.999;
/// Adam's denominator guard.
const ADAM_EPS: f64 = 1e-8;

/// Adam's moments, one pair per network variable; the step count is the caller's (a checkpoint
/// stores it with the moments).
pub(super) struct Adam {
    pub(super) m: Vec<Tensor>,
    pub(super) v: Vec<Tensor>,
}

impl Adam {
    /// Zero moments for `vars`.
    pub(super) fn new(vars: &[Tensor]) -> Self {
        Adam {
            m: vars.iter().map(Tensor::zeros_like).collect(),
            v: vars.iter().map(Tensor::zeros_like).collect(),
        }
    }

    /// Step `t` (1 first) of Adam on `vars`' gradients at learning rate `lr`, the gradients scaled
    /// down together so that their global L2 norm is at most `clip`. Returns that norm before
    /// clipping. Variables without a gradient are left alone.
    pub(super) fn step(&mut self, vars: &mut [Tensor], t: i32, lr: f64, clip: f64) -> Result<f64, tch::TchError> {
        tch::no_grad(|| {
            let grads: Vec<Tensor> = vars.iter().map(Tensor::grad).collect();
            let mut norm2 = 0.0;
            for g in grads.iter().filter(|g| g.defined()) {
                norm2 += f64::try_from(&g.square().sum(Kind::Double))?;
            }
            let norm = norm2.sqrt();
            let scale = (clip / (norm + 1e-6)).min(1.0);
            let (c1, c2) = (1.0 - BETA1.powi(t), 1.0 - BETA2.powi(t));
            for ((var, g), (m, v)) in vars.iter_mut().zip(&grads).zip(self.m.iter().zip(&self.v)) {
                if !g.defined() {
                    continue;
                }
                let g = g * scale;
                m.shallow_clone().f_copy_(&(m * BETA1 + &g * (1.0 - BETA1)))?;
                v.shallow_clone().f_copy_(&(v * BETA2 + g.square() * (1.0 - BETA2)))?;
                let update = (m / c1) / ((v / c2).sqrt() + ADAM_EPS) * lr;
                var.f_copy_(&(&*var - update))?;
            }
            Ok(norm)
        })
    }

    /// The moments as named tensors (`m.I`, `v.I`) for a checkpoint's `state.ot`.
    pub(super) fn named(&self) -> Vec<(String, Tensor)> {
        let mut named = Vec::with_capacity(2 * self.m.len());
        for (i, (m, v)) in self.m.iter().zip(&self.v).enumerate() {
            named.push((format!("m.{i}"), m.shallow_clone()));
            named.push((format!("v.{i}"), v.shallow_clone()));
        }
        named
    }

    /// Restores the moments from a checkpoint's tensors; the name of the first missing one
    /// otherwise.
    pub(super) fn restore(&mut self, tensors: &[(String, Tensor)]) -> Result<(), String> {
        let find = |name: String| {
            tensors
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, t)| t.shallow_clone())
                .ok_or(name)
        };
        for (i, (m, v)) in self.m.iter_mut().zip(&mut self.v).enumerate() {
            *m = find(format!("m.{i}"))?;
            *v = find(format!("v.{i}"))?;
        }
        Ok(())
    }
}
