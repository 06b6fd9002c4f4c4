//! Deterministic, portable random-number streams.

use rand::SeedableRng;

/// The project's one named generator (portable, unlike `StdRng`).
pub type Rng64 = rand_xoshiro::Xoshiro256PlusPlus;

/// One step of SplitMix64: a bijective 64-bit mixer.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A generator for stream `stream` of run `seed`: the same (seed, stream) always gives the same
/// sequence, and distinct streams are decorrelated (SplitMix64 of seed and stream, then
/// Xoshiro256++'s own SplitMix64 seeding).
pub fn rng_from_seed(seed: u64, stream: u64) -> Rng64 {
    let s = splitmix64(seed ^ splitmix64(stream.wrapping_add(0xD1B5_4A32_D192_ED03)));
    Rng64::seed_from_u64(s)
}

/// The offset basis of 64-bit FNV-1a: the hash of no bytes.
pub const FNV1A64_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// One byte of 64-bit FNV-1a: the hash of the bytes so far (`h`) extended by `byte`, for
/// digests built up step by step (the soak's action digest).
#[inline]
pub fn fnv1a64_step(h: u64, byte: u8) -> u64 {
    (h ^ byte as u64).wrapping_mul(0x0000_0100_0000_01b3)
}

/// A stable 64-bit FNV-1a hash, used for configuration hashes and digests (not
/// cryptographic).
///
/// # Examples
///
/// ```
/// assert_eq!(rtqmdp_world::fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
/// assert_ne!(rtqmdp_world::fnv1a64(b"a"), rtqmdp_world::fnv1a64(b"b"));
/// ```
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(FNV1A64_OFFSET, |h, &b| fnv1a64_step(h, b))
}
