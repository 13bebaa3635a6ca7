//! Demonstrations for imitation learning: expert plans replayed in the simulator, every
//! agent-step stored with the network input `alpha-core`'s `observe` built and the expert's
//! label ([`generate`]), in a compact, versioned, checksummed file ([`format`]).
//!
//! # What a sample holds
//! The parts of the agent's [`Observation`](alpha_core::Observation), losslessly: the raw
//! static-graph tokens (integers), the 9 × 9 view as bits, the goal vector (f32) and the
//! valid-action mask; the step's broadcast intent records (f32) are stored once per step and
//! shared by the team. [`Episode::input`] turns them into the
//! [`NetworkInput`](alpha_core::NetworkInput) with `alpha-core`'s own normalisation
//! ([`NetworkInput::from_parts`](alpha_core::NetworkInput::from_parts)): **bit-identical** to
//! what `observe` + `normalise` built at generation time, for any feature scales. Labels: the
//! expert's action, whether the valid-action mask allows it, whether it follows another agent
//! into the cell it leaves (the robot's veto would turn it into a wait), whether it is a
//! back-step, and the blocking label where the [`BlockingScope`] applies. Nothing is dropped:
//! [`Label::executable`] tells a trainer which labels a robot could carry out.
//!
//! # Trajectory order
//! Ids cost no bytes: a chunk is one episode (its id is the instance's number in the run),
//! samples are step-major inside it. A trainer that runs the LSTM along each agent's trajectory
//! reads one [`Episode`] at a time ([`DataReader::next_episode`]) and walks
//! [`Episode::step_samples`] for step 0, 1, …, one batch row per agent, or one agent's
//! [`Episode::trajectory`].
//!
//! # Layout (all integers little-endian)
//! ```text
//! prefix   "ALPHADEM"  version u16 (=1)  reserved u16  header length u32  header CRC-32 u32
//! header   JSON: intent horizon, thinning, the generator's settings and shard
//! chunk*   tag u8 (1 = episode, 2 = end)  payload length u32  payload CRC-32 u32  payload
//! episode  id u64  seed u64  map kind u8  size, height, width, agents u16  steps u32
//!          goals (row, col u16) × agents
//!          per step: records × agents   (cell, next: 4 × u16; mean row/col, var row/col,
//!                                        dir row/col, mag: 7 × f32) = 36 bytes
//!                    samples × agents   (view 324 bits = 41 bytes; goal vector 4 × f32;
//!                                        valid-action bits u8; action u8; flags u8;
//!                                        token count u8; ego index u8;
//!                                        tokens × (rel_row, rel_col i16; na, dg, od u16))
//! end      episodes u64  samples u64     (a file without it is truncated)
//! ```
//! Bytes per sample: 36 (the agent's record) + 62 + 10 per static token (2 to 50; a room map
//! of side 40 keeps about 20–50), plus per episode 38 + 4 per agent (frame included). No
//! timings are stored: a file depends only on its settings. CRC-32 is ISO-HDLC (zlib's).
//! The reader checks every CRC, every field's range, the totals of the end marker and that
//! nothing follows it; a failure names the file, the byte offset and what is wrong.

pub mod dagger;
pub mod format;
pub mod generate;
pub mod stats;

pub use dagger::{RolloutConfig, RolloutRobots, rollout_file, rollout_instance};
pub use format::{
    DataError, DataHeader, DataReader, DataWriter, EncodedEpisode, Episode, EpisodeEncoder, EpisodeInfo, Label, Sample,
};
pub use generate::{
    BlockingScope, Expert, GenConfig, GenError, GenReport, Generated, InstanceSpec, RolloutOutcome, Skip, StepRecorder,
    generate_file, generate_instance, record_episode, write_instances,
};
pub use stats::LabelStats;
