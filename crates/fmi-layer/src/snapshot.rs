//! The serialized FMU state: a versioned little-endian byte layout without pointers,
//! so that a state written by one process can be read by another (fmusim does that).
//!
//! Layout: magic `b"FMI2STAT"`, format version (u32), GUID length (u32) and bytes,
//! payload length (u64), payload, FNV-1a-64 checksum (u64) of everything before it.
//! Decoding checks each of these, and every real in the payload must be finite, so that
//! truncated, corrupted, foreign or NaN-bearing bytes are refused before anything changes.

const MAGIC: &[u8; 8] = b"FMI2STAT";
// 2: the layer's run (tolerance, start time, input rates) before the model's bytes,
// and the solver's state tagged with its kind.
// 3: the exact solver's Taylor integrator (its pending step) in place of DOP853's memory.
// 4: the exact solver's fundamental-motion companion says since when it waits.
// 5: the perturbation solvers' Taylor integrator (its pending step, its input key) in
// place of DOP853's memory and dense step.
const FORMAT_VERSION: u32 = 5;

/// Why a serialized state was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum DecodeError {
    /// Fewer bytes than the layout needs.
    Truncated,
    /// Not a state written by this FMU family.
    BadMagic,
    /// Written by an incompatible version of the layout.
    Version(u32),
    /// Written by an FMU with another GUID.
    ForeignGuid(String),
    /// The checksum does not match: the bytes were changed.
    Checksum,
    /// A real field is NaN or infinite.
    NonFinite(&'static str),
    /// A field has a value outside its domain.
    Invalid(String),
    /// Bytes left over after the payload.
    TrailingBytes,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::Truncated => write!(f, "the serialized state is truncated"),
            DecodeError::BadMagic => write!(f, "the bytes are not a serialized FMU state"),
            DecodeError::Version(v) => write!(
                f,
                "serialized state format version {v} is not supported (this FMU writes {FORMAT_VERSION})"
            ),
            DecodeError::ForeignGuid(g) => {
                write!(f, "the serialized state belongs to another FMU (GUID {g})")
            }
            DecodeError::Checksum => write!(f, "the serialized state is corrupted (checksum mismatch)"),
            DecodeError::NonFinite(n) => write!(f, "the serialized state holds a non-finite value for {n}"),
            DecodeError::Invalid(s) => write!(f, "the serialized state is invalid: {s}"),
            DecodeError::TrailingBytes => write!(f, "the serialized state has trailing bytes"),
        }
    }
}

fn fnv1a_64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Writes the payload of a serialized state.
#[derive(Default)]
pub struct Encoder {
    buf: Vec<u8>,
}

impl Encoder {
    /// Appends a real.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends a 32-bit integer.
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends a 64-bit unsigned integer.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Appends reals.
    pub fn f64s(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }
    /// Appends 64-bit unsigned integers.
    pub fn u64s(&mut self, v: &[u64]) {
        for &x in v {
            self.u64(x);
        }
    }
    /// Appends a byte.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// Appends a boolean.
    pub fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }

    /// Wraps the payload in the versioned, checksummed envelope.
    pub fn finish(self, guid: &str) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.buf.len() + guid.len() + 40);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
        out.extend_from_slice(guid.as_bytes());
        out.extend_from_slice(&(self.buf.len() as u64).to_le_bytes());
        out.extend_from_slice(&self.buf);
        let sum = fnv1a_64(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }
}

/// The payload of intact serialized bytes of the FMU with this GUID (for tests that
/// forge states: a checksum guards against accidents, not against intent).
pub fn payload<'a>(bytes: &'a [u8], guid: &str) -> Result<&'a [u8], DecodeError> {
    let d = Decoder::open(bytes, guid)?;
    Ok(&d.bytes[d.pos..])
}

/// Wraps a payload in the envelope, as [`Encoder::finish`] does.
pub fn wrap(payload: &[u8], guid: &str) -> Vec<u8> {
    Encoder {
        buf: payload.to_vec(),
    }
    .finish(guid)
}

/// Reads the payload of a serialized state.
pub struct Decoder<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Decoder<'a> {
    /// Checks the envelope (magic, version, GUID, length, checksum) and returns a
    /// decoder positioned at the payload.
    pub fn open(bytes: &'a [u8], guid: &str) -> Result<Self, DecodeError> {
        if bytes.len() < 8 + 4 + 4 + 8 + 8 {
            return Err(DecodeError::Truncated);
        }
        if &bytes[..8] != MAGIC {
            return Err(DecodeError::BadMagic);
        }
        let mut d = Decoder { bytes, pos: 8 };
        let version = d.u32()?;
        if version != FORMAT_VERSION {
            return Err(DecodeError::Version(version));
        }
        let guid_len = d.u32()? as usize;
        let g = d.take(guid_len)?;
        let payload_len = d.u64()? as usize;
        let payload_start = d.pos;
        let end = payload_start
            .checked_add(payload_len)
            .ok_or(DecodeError::Truncated)?;
        if bytes.len() < end + 8 {
            return Err(DecodeError::Truncated);
        }
        if bytes.len() > end + 8 {
            return Err(DecodeError::TrailingBytes);
        }
        let stored = u64::from_le_bytes(bytes[end..end + 8].try_into().unwrap());
        if stored != fnv1a_64(&bytes[..end]) {
            return Err(DecodeError::Checksum);
        }
        if g != guid.as_bytes() {
            return Err(DecodeError::ForeignGuid(
                String::from_utf8_lossy(g).into_owned(),
            ));
        }
        Ok(Decoder {
            bytes: &bytes[..end],
            pos: payload_start,
        })
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let end = self.pos.checked_add(n).ok_or(DecodeError::Truncated)?;
        let s = self
            .bytes
            .get(self.pos..end)
            .ok_or(DecodeError::Truncated)?;
        self.pos = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    /// Reads a 64-bit unsigned integer.
    pub fn u64(&mut self) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    /// Reads a finite real; `name` goes into the error.
    pub fn f64(&mut self, name: &'static str) -> Result<f64, DecodeError> {
        let v = f64::from_le_bytes(self.take(8)?.try_into().unwrap());
        if v.is_finite() {
            Ok(v)
        } else {
            Err(DecodeError::NonFinite(name))
        }
    }
    /// Reads `N` finite reals (what [`Encoder::f64s`] wrote).
    pub fn f64s<const N: usize>(&mut self, name: &'static str) -> Result<[f64; N], DecodeError> {
        let mut out = [0.0; N];
        for x in &mut out {
            *x = self.f64(name)?;
        }
        Ok(out)
    }
    /// Reads `N` 64-bit unsigned integers (what [`Encoder::u64s`] wrote).
    pub fn u64s<const N: usize>(&mut self) -> Result<[u64; N], DecodeError> {
        let mut out = [0; N];
        for x in &mut out {
            *x = self.u64()?;
        }
        Ok(out)
    }
    /// Reads a 32-bit integer.
    pub fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    /// Reads a byte.
    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }
    /// Reads a boolean (0 or 1).
    pub fn bool(&mut self, name: &'static str) -> Result<bool, DecodeError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(DecodeError::Invalid(format!(
                "{name}: {b} is not a boolean"
            ))),
        }
    }
    /// Succeeds only when the whole payload was consumed.
    pub fn finish(self) -> Result<(), DecodeError> {
        if self.pos == self.bytes.len() {
            Ok(())
        } else {
            Err(DecodeError::TrailingBytes)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        let mut e = Encoder::default();
        e.f64(1.5);
        e.i32(-3);
        e.bool(true);
        e.finish("{guid}")
    }

    #[test]
    fn round_trip() {
        let bytes = sample();
        let mut d = Decoder::open(&bytes, "{guid}").unwrap();
        assert_eq!(d.f64("a").unwrap(), 1.5);
        assert_eq!(d.i32().unwrap(), -3);
        assert!(d.bool("c").unwrap());
        d.finish().unwrap();
    }

    #[test]
    fn every_truncation_and_every_flipped_byte_is_refused() {
        let bytes = sample();
        for n in 0..bytes.len() {
            assert!(
                Decoder::open(&bytes[..n], "{guid}").is_err(),
                "truncated at {n}"
            );
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(Decoder::open(&b, "{guid}").is_err(), "flipped byte {i}");
        }
    }

    #[test]
    fn foreign_guid_and_nan_are_refused() {
        let bytes = sample();
        assert!(matches!(
            Decoder::open(&bytes, "{other}"),
            Err(DecodeError::ForeignGuid(_))
        ));
        let mut e = Encoder::default();
        e.f64(f64::NAN);
        let bytes = e.finish("{guid}");
        let mut d = Decoder::open(&bytes, "{guid}").unwrap();
        assert_eq!(d.f64("x"), Err(DecodeError::NonFinite("x")));
    }
}
