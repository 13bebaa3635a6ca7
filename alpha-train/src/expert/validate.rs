//! Plan validation, metrics and labels.
