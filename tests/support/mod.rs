//! Helpers shared by the integration tests.
#![allow(dead_code)]
pub mod paper_like;
pub mod rng;
