//! Mutations of a serialized FMU state, and the forger that makes the envelope match
//! again (payload length and checksum), as an attacker would: the checksum catches
//! accidents only, so what is behind it must be validated as strictly as the calls that
//! would have produced it.
//!
//! The envelope as `fmi_layer::snapshot` writes it: magic (8 bytes), format version
//! (u32), GUID length (u32) and GUID, payload length (u64), payload, FNV-1a-64 of
//! everything before it (u64). The harness checks that `fix` leaves an intact state
//! unchanged, so a change of the layout is noticed (invariant `harness`).

use super::Input;

fn fnv1a_64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Where the payload starts, if the header parses.
fn payload_start(b: &[u8]) -> Option<usize> {
    let n = u32::from_le_bytes(b.get(12..16)?.try_into().ok()?) as usize;
    let start = 16usize.checked_add(n)?.checked_add(8)?;
    (start + 8 <= b.len()).then_some(start)
}

/// The bytes with the payload length and the checksum recomputed to match.
pub fn fix(bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    if b.len() < 16 {
        return b;
    }
    if let Some(start) = payload_start(&b) {
        let len = (b.len() - 8 - start) as u64;
        b[start - 8..start].copy_from_slice(&len.to_le_bytes());
    }
    let end = b.len() - 8;
    let sum = fnv1a_64(&b[..end]);
    b[end..].copy_from_slice(&sum.to_le_bytes());
    b
}

/// An offset into the payload (field-aligned, mostly: the layer's header fields are
/// three u64/f64 and a bool, then the model's fields), or anywhere.
fn offset(b: &[u8], inp: &mut Input) -> usize {
    let len = b.len().max(1);
    let Some(start) = payload_start(b) else {
        return inp.below(len);
    };
    let payload = b.len() - 8 - start;
    let at = match inp.below(4) {
        0 => start + 8 * inp.below(4),
        1 => start + 25 + 8 * inp.below(payload.saturating_sub(25) / 8 + 1),
        2 => start + 8 * inp.below(payload / 8 + 1),
        _ => inp.below(len),
    };
    at.min(len - 1)
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    for (i, byte) in v.to_le_bytes().iter().enumerate() {
        if let Some(x) = b.get_mut(at + i) {
            *x = *byte;
        }
    }
}

fn get_f64(b: &[u8], at: usize) -> f64 {
    let mut w = [0u8; 8];
    for (i, x) in w.iter_mut().enumerate() {
        *x = b.get(at + i).copied().unwrap_or(0);
    }
    f64::from_le_bytes(w)
}

/// Applies one mutation chosen by `inp`.
pub fn mutate(b: &mut Vec<u8>, inp: &mut Input) {
    if b.is_empty() {
        b.push(inp.u8());
        return;
    }
    let at = offset(b, inp);
    match inp.below(9) {
        0 => b[at] ^= 1 << inp.below(8),
        1 => b[at] = inp.u8(),
        2 => {
            // The state machine's codes as the layer encodes them (one bit each), and
            // values no state has.
            let codes = [0u64, 1, 2, 4, 8, 16, 32, 64, 128, 256, 3, 512, u64::MAX];
            put_u64(b, at, codes[inp.below(codes.len())]);
        }
        3 => {
            let v = [
                f64::NAN,
                f64::INFINITY,
                f64::NEG_INFINITY,
                -5.0,
                0.0,
                -0.0,
                1e300,
                5e-324,
                1e-300,
                -1.0,
                1e76,
            ][inp.below(11)];
            put_u64(b, at, v.to_bits());
        }
        4 => {
            let x = get_f64(b, at);
            let k = [-1.0, 2.0, 1e10, 1e-10, 0.0, 1e4, 0.5][inp.below(7)];
            put_u64(b, at, (x * k).to_bits());
        }
        5 => b.truncate(at),
        6 => b.insert(at, inp.u8()),
        7 => {
            let n = 1 + inp.below(16);
            b.drain(at..(at + n).min(b.len()));
        }
        _ => b[at] = 2 + inp.below(254) as u8,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fix_restores_the_checksum_after_a_flip() {
        let mut b = b"FMI2STAT\x01\0\0\0\x02\0\0\0ab".to_vec();
        b.extend_from_slice(&3u64.to_le_bytes());
        b.extend_from_slice(b"xyz");
        let sum = fnv1a_64(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        assert_eq!(fix(&b), b);
        let mut m = b.clone();
        m[27] ^= 1;
        assert_ne!(fix(&m)[m.len() - 8..], b[b.len() - 8..]);
        m.push(7);
        let f = fix(&m);
        assert_eq!(u64::from_le_bytes(f[18..26].try_into().unwrap()), 4);
    }
}
