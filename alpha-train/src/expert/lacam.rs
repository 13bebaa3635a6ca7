//! LaCAM and LaCAM*.
