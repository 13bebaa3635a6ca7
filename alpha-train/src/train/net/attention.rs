//! The attention-focusing layer and the pre-LayerNorm encoder layer, batched, with padding
//! masks: a padded token is never attended to (its score is `−∞`), so each input sees only its
//! own real tokens, as `alpha-core`'s layers do.

use alpha_core::nn::norm::LAYER_NORM_EPS;
use tch::{Kind, Tensor};

use super::Params;
use super::linear::Linear;
use crate::train::TrainError;

/// Row `ego[b]` of each `x[b]`: `[B, N, d]` → `[B, d]`.
pub(crate) fn gather_ego(x: &Tensor, ego: &Tensor) -> Tensor {
    let size = x.size();
    let d = size.last().copied().unwrap_or(0);
    let index = ego.view([-1, 1, 1]).expand([-1, 1, d], false);
    x.gather(1, &index, false).squeeze_dim(1)
}

/// Softmax over the last dimension with the masked-out (`mask` false) entries at 0; `mask`
/// broadcasts against `scores`.
fn masked_softmax(scores: &Tensor, mask: &Tensor) -> Tensor {
    scores
        .masked_fill(&mask.logical_not(), f64::NEG_INFINITY)
        .softmax(-1, Kind::Float)
}

/// The attention-focusing layer `{prefix}`: `q = W_Q u_ego`, `s_j = q · W_K u_j / √d` over the
/// real tokens, `α = softmax(s)`, `u_j ← α_j u_j` (no biases).
#[derive(Debug)]
pub(crate) struct Focus {
    wq: Tensor,
    wk: Tensor,
}

impl Focus {
    /// The layer `{prefix}.wq`, `{prefix}.wk` of `params`.
    pub(crate) fn new(params: &Params, prefix: &str) -> Result<Self, TrainError> {
        Ok(Focus {
            wq: params.get(&format!("{prefix}.wq"))?,
            wk: params.get(&format!("{prefix}.wk"))?,
        })
    }

    /// `u` `[B, N, d]`, `mask` `[B, N]`, `ego` `[B]` → the scaled tokens `[B, N, d]`.
    pub(crate) fn forward(&self, u: &Tensor, mask: &Tensor, ego: &Tensor) -> Tensor {
        let d = u.size().last().copied().unwrap_or(1) as f64;
        let q = gather_ego(u, ego).linear::<&Tensor>(&self.wq, None);
        // q · (W_K u_j) = (W_Kᵀ q) · u_j: one product instead of N.
        let r = q.matmul(&self.wk);
        let scores = u.matmul(&r.unsqueeze(-1)).squeeze_dim(-1) / d.sqrt();
        u * masked_softmax(&scores, mask).unsqueeze(-1)
    }
}

/// A LayerNorm's gain and shift.
#[derive(Debug)]
struct Norm {
    gain: Tensor,
    bias: Tensor,
}

impl Norm {
    fn new(params: &Params, name: &str) -> Result<Self, TrainError> {
        Ok(Norm {
            gain: params.get(&format!("{name}.gain"))?,
            bias: params.get(&format!("{name}.bias"))?,
        })
    }

    fn forward(&self, x: &Tensor) -> Tensor {
        let d = x.size().last().copied().unwrap_or(0);
        x.layer_norm(
            [d],
            Some(&self.gain),
            Some(&self.bias),
            f64::from(LAYER_NORM_EPS),
            false,
        )
    }
}

/// The encoder layer `{prefix}`: `x ← x + W_O MHA(LN1(x)) + b_O`, then
/// `x ← x + W_2 ReLU(W_1 LN2(x) + b_1) + b_2`, heads of width `d / heads`, scores scaled by
/// `1/√(d / heads)`, keys and values from the real tokens only.
#[derive(Debug)]
pub(crate) struct Encoder {
    heads: i64,
    ln1: Norm,
    wq: Tensor,
    bq: Tensor,
    wk: Tensor,
    bk: Tensor,
    wv: Tensor,
    bv: Tensor,
    wo: Tensor,
    bo: Tensor,
    ln2: Norm,
    ffn1: Linear,
    ffn2: Linear,
}

impl Encoder {
    /// The layer `{prefix}.*` of `params` with `heads` heads.
    pub(crate) fn new(params: &Params, prefix: &str, heads: i64) -> Result<Self, TrainError> {
        let get = |part: &str| params.get(&format!("{prefix}.{part}"));
        Ok(Encoder {
            heads,
            ln1: Norm::new(params, &format!("{prefix}.ln1"))?,
            wq: get("wq")?,
            bq: get("bq")?,
            wk: get("wk")?,
            bk: get("bk")?,
            wv: get("wv")?,
            bv: get("bv")?,
            wo: get("wo")?,
            bo: get("bo")?,
            ln2: Norm::new(params, &format!("{prefix}.ln2"))?,
            ffn1: Linear::new(params, &format!("{prefix}.ffn1"))?,
            ffn2: Linear::new(params, &format!("{prefix}.ffn2"))?,
        })
    }

    /// `x` `[B, N, d]`, `mask` `[B, N]`. With `ego` (`[B]`, the last layer of a graph) only the
    /// ego token's output, `[B, d]`; without, every token's, `[B, N, d]`.
    pub(crate) fn forward(&self, x: &Tensor, mask: &Tensor, ego: Option<&Tensor>) -> Tensor {
        let l = self.ln1.forward(x);
        let x = match ego {
            Some(ego) => gather_ego(x, ego) + self.attend_ego(&l, mask, ego).linear(&self.wo, Some(&self.bo)),
            None => x + self.attend_all(&l, mask).linear(&self.wo, Some(&self.bo)),
        };
        &x + self.ffn2.forward(&self.ffn1.forward(&self.ln2.forward(&x)).relu())
    }

    /// Every token's concatenated heads `z`, `[B, N, d]`, from the LN1 outputs `l`.
    fn attend_all(&self, l: &Tensor, mask: &Tensor) -> Tensor {
        let size = l.size();
        let (b, n, d) = (size[0], size[1], size[2]);
        let dh = d / self.heads;
        let split = |t: Tensor| t.view([b, n, self.heads, dh]).transpose(1, 2);
        let q = split(l.linear(&self.wq, Some(&self.bq)));
        let k = split(l.linear(&self.wk, Some(&self.bk)));
        let v = split(l.linear(&self.wv, Some(&self.bv)));
        let scores = q.matmul(&k.transpose(-2, -1)) / (dh as f64).sqrt();
        let z = masked_softmax(&scores, &mask.view([b, 1, 1, n])).matmul(&v);
        z.transpose(1, 2).contiguous().view([b, n, d])
    }

    /// The ego token's concatenated heads `z`, `[B, d]`, without a key or a value of any token
    /// (`alpha-core`'s ego form): per head `r_h = W_K,hᵀ q_h`, `s_hj = r_h · l_j / √dh` (the
    /// term `q_h · b_K,h` is common to every `j` and cancels in the softmax),
    /// `m_h = Σ_j β_hj l_j`, `z_h = W_V,h m_h + b_V,h`.
    fn attend_ego(&self, l: &Tensor, mask: &Tensor, ego: &Tensor) -> Tensor {
        let size = l.size();
        let (b, n, d) = (size[0], size[1], size[2]);
        let (h, dh) = (self.heads, d / self.heads);
        let q = gather_ego(l, ego).linear(&self.wq, Some(&self.bq)).view([b, h, 1, dh]);
        let r = q.matmul(&self.wk.view([h, dh, d])).squeeze_dim(2);
        let scores = r.matmul(&l.transpose(1, 2)) / (dh as f64).sqrt();
        let m = masked_softmax(&scores, &mask.view([b, 1, n])).matmul(l);
        let z = self.wv.view([h, dh, d]).matmul(&m.unsqueeze(-1)).squeeze_dim(-1) + self.bv.view([h, dh]);
        z.view([b, d])
    }
}
