//! The GUID of the model description, derived from its text.
//!
//! One function, used by each model's `build.rs` (through [`crate::build`]: the GUID
//! baked into the library) and by the xtask (the GUID written into the packaged
//! `modelDescription.xml`), so the two can never disagree; any change of the template's
//! text changes the GUID.

/// FNV-1a, 128 bit: a well-specified, dependency-free hash. Collision resistance against
/// an adversary is not needed; telling two interface versions apart is.
pub fn fnv1a_128(bytes: &[u8]) -> u128 {
    const OFFSET: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
    const PRIME: u128 = 0x0000_0000_0100_0000_0000_0000_0000_013b;
    let mut hash = OFFSET;
    for &b in bytes {
        hash ^= u128::from(b);
        hash = hash.wrapping_mul(PRIME);
    }
    hash
}

/// The GUID for a model description template, formatted `{8-4-4-4-12}`.
///
/// Line endings are normalised first so that a checkout with CRLF endings gives the
/// same GUID as one with LF endings.
pub fn guid_of_template(template: &str) -> String {
    let normalised = template.replace("\r\n", "\n");
    let h = fnv1a_128(normalised.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        (h >> 96) as u32,
        (h >> 80) as u16,
        (h >> 64) as u16,
        (h >> 48) as u16,
        (h & 0xffff_ffff_ffff) as u64
    )
}
