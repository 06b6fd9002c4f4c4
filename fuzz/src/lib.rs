//! Helpers shared by the fuzz targets: a reader that turns the fuzzer's bytes into numbers.

/// Reads numbers from fuzz input; once the bytes run out every read returns zero.
pub struct Bytes<'a> {
    data: &'a [u8],
}

/// Special values an `f64` read may produce: the edge cases of IEEE 754 and of the field's scale.
const SPECIAL: [f64; 16] = [
    0.0,
    -0.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    1e300,
    -1e300,
    1e154,
    1.0,
    std::f64::consts::PI,
    -std::f64::consts::PI,
];

impl<'a> Bytes<'a> {
    /// A reader over `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data }
    }

    /// True when every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The next byte (0 once exhausted).
    pub fn u8(&mut self) -> u8 {
        match self.data.split_first() {
            Some((&b, rest)) => {
                self.data = rest;
                b
            }
            None => 0,
        }
    }

    /// The next 2 bytes, little-endian.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }

    /// The next 8 bytes, little-endian.
    pub fn u64(&mut self) -> u64 {
        let mut b = [0u8; 8];
        for x in &mut b {
            *x = self.u8();
        }
        u64::from_le_bytes(b)
    }

    /// An `f64` chosen by a tag byte: a raw bit pattern (any NaN, subnormal, huge), one of
    /// [`SPECIAL`], or a "plausible" value `i16 × scale` (mm or rad ranges), so that the
    /// fuzzer reaches both the screening and the arithmetic behind it.
    pub fn f64_with_scale(&mut self, scale: f64) -> f64 {
        let tag = self.u8();
        match tag % 4 {
            0 => f64::from_bits(self.u64()),
            1 => SPECIAL[(tag >> 2) as usize % SPECIAL.len()],
            _ => self.u16() as i16 as f64 * scale,
        }
    }
}
