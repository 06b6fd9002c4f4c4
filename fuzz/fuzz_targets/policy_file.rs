//! Fuzz target `policy_file`: arbitrary bytes as a policy file, verified by
//! `rtqmdp_policy::verify_bytes` (the checks `PolicyFile::open` makes on its memory map).
//!
//! The bytes are verified twice: as given, and with the trailing CRC-32 recomputed, so that
//! the fuzzer also gets past the checksum to the header, state-space and length checks.
//! Verification may refuse but must not panic; when it accepts, the V\* and π\* ranges that
//! `PolicyFile::values()` / `policy()` slice must lie inside the buffer, before the checksum,
//! and be `4 n` and `n` bytes long.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rtqmdp_policy::{PolicyError, verify_bytes};
use std::path::Path;

fn check(bytes: &[u8], expected_hash: Option<&str>) -> Result<(), PolicyError> {
    let layout = verify_bytes(bytes, Path::new("fuzz.rtqp"), expected_hash)?;
    let n = layout.states();
    let (v, p) = (layout.values_range(), layout.policy_range());
    assert_eq!(n, layout.header().space.len());
    assert!(n > 0, "a state space has at least one cell");
    assert_eq!(v.len(), 4 * n);
    assert_eq!(p.len(), n);
    assert_eq!(v.start % 64, 0, "V* is 64-byte aligned in the file");
    assert_eq!(v.end, p.start);
    assert!(p.end + 4 <= bytes.len(), "arrays end before the checksum");
    assert!(!layout.header().actions.is_empty() && layout.header().actions.len() <= rtqmdp_mdp::MAX_ACTIONS);
    if let Some(h) = expected_hash {
        assert_eq!(layout.header().config_hash, h);
    }
    // What PolicyFile::values() / policy() read: index the same ranges.
    let values: f64 = bytes[v].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).sum();
    let codes: usize = bytes[p].iter().map(|&c| c as usize).sum();
    std::hint::black_box((values, codes));
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    // The first byte chooses whether a configuration hash is expected (as `open(_, Some(h))`).
    let Some((&mode, bytes)) = data.split_first() else { return };
    let expected = if mode & 1 == 1 { Some("0123456789abcdef") } else { None };
    let _ = check(bytes, expected);
    if bytes.len() >= 4 {
        let mut fixed = bytes.to_vec();
        let body = fixed.len() - 4;
        let crc = crc32fast::hash(&fixed[..body]);
        fixed[body..].copy_from_slice(&crc.to_le_bytes());
        if let Err(e) = check(&fixed, expected) {
            assert!(!matches!(e, PolicyError::Checksum { .. }), "the checksum was fixed: {e}");
        }
    }
});
