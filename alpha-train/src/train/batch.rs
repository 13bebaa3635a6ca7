//! Batched network inputs and LSTM states.

use alpha_core::LstmState;
use alpha_core::capacity::{FOV_CHANNELS, FOV_SIZE, MAX_AGENTS, MAX_HIDDEN, MAX_NODES};
use alpha_core::net_config::ACTIONS;
use alpha_core::observation::{DYNAMIC_FEATURES, NetworkInput, STATIC_FEATURES};
use tch::{Device, Kind, Tensor};

use super::TrainError;

/// A batch of `B` network inputs as tensors. Each graph is padded to the batch's longest
/// (`Ns` static, `Nd` dynamic tokens, not the capacities: a batch of 8-agent observations costs
/// what 8 tokens cost) and its mask marks the real tokens.
#[derive(Debug)]
pub struct Batch {
    /// The local views, `[B, 4, 9, 9]`.
    pub fov: Tensor,
    /// The goal vectors, `[B, 4]`.
    pub vector: Tensor,
    /// Static tokens, `[B, Ns, 5]`, zero past each input's `static_len`.
    pub static_tokens: Tensor,
    /// Real static tokens, `[B, Ns]` bool.
    pub static_mask: Tensor,
    /// The ego index among the static tokens, `[B]` i64.
    pub static_ego: Tensor,
    /// Dynamic tokens, `[B, Nd, 9]`, the ego's own record first.
    pub dynamic_tokens: Tensor,
    /// Real dynamic tokens, `[B, Nd]` bool.
    pub dynamic_mask: Tensor,
    /// Valid actions, `[B, 5]` bool.
    pub valid: Tensor,
}

impl Batch {
    /// Stacks `inputs` (as `alpha-core`'s `normalise` builds them) onto `device`.
    ///
    /// Errors: [`TrainError::EmptyBatch`]; [`TrainError::Input`] for an input with no static or
    /// no dynamic token, more than the capacities, or its ego index outside its static tokens.
    pub fn new<'a>(inputs: impl IntoIterator<Item = &'a NetworkInput>, device: Device) -> Result<Self, TrainError> {
        let inputs: Vec<&NetworkInput> = inputs.into_iter().collect();
        for (index, x) in inputs.iter().enumerate() {
            let what = if !(1..=MAX_NODES).contains(&x.static_len) {
                Some("static_len outside 1..=MAX_NODES")
            } else if x.static_ego >= x.static_len {
                Some("static_ego not below static_len")
            } else if !(1..=MAX_AGENTS).contains(&x.dynamic_len) {
                Some("dynamic_len outside 1..=MAX_AGENTS")
            } else {
                None
            };
            if let Some(what) = what {
                return Err(TrainError::Input { index, what });
            }
        }
        let b = inputs.len();
        if b == 0 {
            return Err(TrainError::EmptyBatch);
        }
        let ns = inputs.iter().map(|x| x.static_len).max().unwrap_or(1);
        let nd = inputs.iter().map(|x| x.dynamic_len).max().unwrap_or(1);
        let mut fov: Vec<f32> = Vec::with_capacity(b * FOV_CHANNELS * FOV_SIZE * FOV_SIZE);
        let mut vector: Vec<f32> = Vec::with_capacity(b * 4);
        let mut static_tokens = vec![0.0f32; b * ns * STATIC_FEATURES];
        let mut static_mask = vec![false; b * ns];
        let mut static_ego = Vec::with_capacity(b);
        let mut dynamic_tokens = vec![0.0f32; b * nd * DYNAMIC_FEATURES];
        let mut dynamic_mask = vec![false; b * nd];
        let mut valid = Vec::with_capacity(b * ACTIONS);
        for (i, x) in inputs.iter().enumerate() {
            fov.extend(x.fov.iter().flatten().flatten());
            vector.extend_from_slice(&x.vector);
            let rows = static_tokens.chunks_exact_mut(STATIC_FEATURES).skip(i * ns);
            for (dst, src) in rows.zip(x.static_tokens.iter().take(x.static_len)) {
                dst.copy_from_slice(src);
            }
            static_mask[i * ns..i * ns + x.static_len].fill(true);
            static_ego.push(x.static_ego as i64);
            let rows = dynamic_tokens.chunks_exact_mut(DYNAMIC_FEATURES).skip(i * nd);
            for (dst, src) in rows.zip(x.dynamic_tokens.iter().take(x.dynamic_len)) {
                dst.copy_from_slice(src);
            }
            dynamic_mask[i * nd..i * nd + x.dynamic_len].fill(true);
            valid.extend_from_slice(&x.valid);
        }
        let (b, ns, nd) = (b as i64, ns as i64, nd as i64);
        let side = FOV_SIZE as i64;
        Ok(Batch {
            fov: Tensor::from_slice(&fov)
                .view([b, FOV_CHANNELS as i64, side, side])
                .to_device(device),
            vector: Tensor::from_slice(&vector).view([b, 4]).to_device(device),
            static_tokens: Tensor::from_slice(&static_tokens)
                .view([b, ns, STATIC_FEATURES as i64])
                .to_device(device),
            static_mask: Tensor::from_slice(&static_mask).view([b, ns]).to_device(device),
            static_ego: Tensor::from_slice(&static_ego).to_device(device),
            dynamic_tokens: Tensor::from_slice(&dynamic_tokens)
                .view([b, nd, DYNAMIC_FEATURES as i64])
                .to_device(device),
            dynamic_mask: Tensor::from_slice(&dynamic_mask).view([b, nd]).to_device(device),
            valid: Tensor::from_slice(&valid).view([b, ACTIONS as i64]).to_device(device),
        })
    }

    /// The number of inputs `B`.
    pub fn len(&self) -> i64 {
        self.vector.size().first().copied().unwrap_or(0)
    }

    /// Whether the batch holds no input (never, for a batch [`new`](Self::new) built).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The LSTM states of a batch: hidden and cell vectors, each `[B, H]` f32.
#[derive(Debug)]
pub struct LstmBatch {
    /// Hidden vectors.
    pub h: Tensor,
    /// Cell vectors.
    pub c: Tensor,
}

impl LstmBatch {
    /// `batch` zero states of width `hidden` (the start of an episode).
    pub fn zeros(batch: i64, hidden: i64, device: Device) -> Self {
        LstmBatch {
            h: Tensor::zeros([batch, hidden], (Kind::Float, device)),
            c: Tensor::zeros([batch, hidden], (Kind::Float, device)),
        }
    }

    /// The first `hidden` values of each of `states` (as a [`Robot`](alpha_core::Robot) holds
    /// them), stacked onto `device`.
    ///
    /// Errors: [`TrainError::Shape`] for `hidden` beyond [`MAX_HIDDEN`].
    pub fn from_states(states: &[LstmState], hidden: usize, device: Device) -> Result<Self, TrainError> {
        if hidden > MAX_HIDDEN {
            return Err(TrainError::Shape {
                what: "lstm state width",
                expected: vec![MAX_HIDDEN as i64],
                got: vec![hidden as i64],
            });
        }
        let take = |part: fn(&LstmState) -> &[f32]| -> Vec<f32> {
            states
                .iter()
                .flat_map(|s| part(s).iter().take(hidden).copied())
                .collect()
        };
        let shape = [states.len() as i64, hidden as i64];
        Ok(LstmBatch {
            h: Tensor::from_slice(&take(LstmState::hidden))
                .view(shape)
                .to_device(device),
            c: Tensor::from_slice(&take(LstmState::cell)).view(shape).to_device(device),
        })
    }

    /// The states as `alpha-core` [`LstmState`]s, one a row.
    ///
    /// Errors: libtorch's, or [`LstmState::new`]'s for a width beyond [`MAX_HIDDEN`].
    pub fn to_states(&self) -> Result<Vec<LstmState>, TrainError> {
        let rows = |t: &Tensor| -> Result<Vec<Vec<f32>>, TrainError> {
            let t = t.detach().to_device(Device::Cpu).to_kind(Kind::Float).contiguous();
            Ok(Vec::<Vec<f32>>::try_from(&t)?)
        };
        let (h, c) = (rows(&self.h)?, rows(&self.c)?);
        h.iter()
            .zip(&c)
            .map(|(h, c)| {
                LstmState::new(h, c).map_err(|_| TrainError::Shape {
                    what: "lstm state width",
                    expected: vec![MAX_HIDDEN as i64],
                    got: vec![h.len() as i64],
                })
            })
            .collect()
    }
}
