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
