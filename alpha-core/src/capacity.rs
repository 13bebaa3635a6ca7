//! Fixed capacities of the observation and the network. Every buffer of `alpha-core` is sized
//! from these; exceeding one is an [`Error`](crate::Error), never a silent truncation.

/// Tokens of one agent's static graph, the ego and goal nodes included (50 in the paper).
pub const MAX_NODES: usize = 50;

/// Largest team: records in one robot's dynamic graph, its own included (128, the paper's
/// largest team).
pub const MAX_AGENTS: usize = 128;

/// Skeleton nodes of one map (before the per-agent selection down to `MAX_NODES − 2`).
/// 4 bytes each: 4 KiB.
pub const MAX_MAP_NODES: usize = 1024;

/// Side of the square field of view, centred on the agent (9 in the paper).
pub const FOV_SIZE: usize = 9;

/// Channels of the field of view: agents, own goal, other agents' goals, obstacles.
pub const FOV_CHANNELS: usize = 4;

/// Cells of the shortest path summarised by an intent record, by default (the paper's
/// ablation picks 10).
pub const DEFAULT_INTENT_HORIZON: usize = 10;

/// Largest intent horizon.
pub const MAX_INTENT_HORIZON: usize = 32;

/// Largest token count of one graph in the network: `max(MAX_NODES, MAX_AGENTS)`.
pub const MAX_TOKENS: usize = if MAX_NODES > MAX_AGENTS { MAX_NODES } else { MAX_AGENTS };

/// Largest embedding width `d` of the graph encoders. A token buffer of `MAX_TOKENS × MAX_EMBED`
/// f32 is 32 KiB (64 KiB with the `large-network` feature, where `MAX_EMBED` is 128).
#[cfg(not(feature = "large-network"))]
pub const MAX_EMBED: usize = 64;
/// Largest embedding width `d` of the graph encoders, raised by the `large-network` feature for
/// d = 128 networks (Cortex-M7 class RAM): a token buffer of `MAX_TOKENS × MAX_EMBED` f32 is
/// 64 KiB.
#[cfg(feature = "large-network")]
pub const MAX_EMBED: usize = 128;

/// Largest width of one attention head (`d / heads`). Each per-head key or value buffer of an
/// encoder layer is `MAX_TOKENS × MAX_HEAD_DIM` f32: 8 KiB.
pub const MAX_HEAD_DIM: usize = 16;

/// Largest hidden width of an encoder's feed-forward block (a 1 KiB f32 vector).
pub const MAX_FFN: usize = 256;

/// Largest width of the merged features, the residual block and the LSTM (`H`). The LSTM state
/// of one robot is `2 × MAX_HIDDEN` f32 (1 KiB), its gate buffer `4 × MAX_HIDDEN` (2 KiB).
#[cfg(not(feature = "large-network"))]
pub const MAX_HIDDEN: usize = 128;
/// Largest width of the merged features, the residual block and the LSTM (`H`), raised by the
/// `large-network` feature for H = 256 networks: the LSTM state of one robot is 2 KiB, its gate
/// buffer 4 KiB.
#[cfg(feature = "large-network")]
pub const MAX_HIDDEN: usize = 256;

/// Largest channel count of a convolution of the local-view CNN. One activation map of
/// `MAX_CNN_CHANNELS × 9 × 9` f32 is 5 KiB.
pub const MAX_CNN_CHANNELS: usize = 32;

/// Largest input of one int8 product (the buffer its quantized input goes into, 1 byte each):
/// a whole convolution input of up to `MAX_CNN_CHANNELS × 9 × 9` values, or one vector.
pub const MAX_QUANT_INPUT: usize = MAX_CNN_CHANNELS * FOV_SIZE * FOV_SIZE;
