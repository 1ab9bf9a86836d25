//! Helpers shared by the unit tests.

/// A xorshift generator from `seed`, uniform in [0, 1): deterministic random cases without a
/// crate.
pub(crate) fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}
