//! The evaluation harness behind `alpha eval`: suites as data, policies side by side, one row per
//! episode in `episodes.csv`, and the tables and plots made from those rows.
//!
//! - [`suite`] — which maps, team sizes and instances; the built-in `paper-room`, `movingai`
//!   and `mixed`, a folder of MovingAI pairs (`dir:PATH`) or a suite file.
//! - [`policy`] — the `--policy` values and how a model's blob is loaded.
//! - [`run`] — the parallel, resumable, shardable run.
//! - [`episodes`] — `episodes.csv`.
//! - [`summary`] — the per-cell means, `summary.md` and `summary.json`.
//! - [`outputs`] — everything a finished run writes (tables, plots, GIFs), and `merge`.

pub mod episodes;
pub mod outputs;
pub mod policy;
pub mod run;
pub mod suite;
pub mod summary;

pub use episodes::{EpisodeOutcome, EpisodeRow};
pub use policy::{LoadedPolicy, PibtOptions, PolicySpec};
pub use run::{EvalError, RunInfo, RunOptions, Shard, run};
pub use suite::{Block, EpisodeSpec, MapSource, Suite, SuiteError};
