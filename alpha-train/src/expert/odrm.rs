//! ODrM*.
