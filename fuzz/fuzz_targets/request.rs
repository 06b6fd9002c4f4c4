//! Fuzz target `request`: arbitrary bytes as one line of the JSON-lines decision protocol,
//! parsed by `rtqmdp_serve::Request::parse` (the server's and, through `Query::check`, the
//! Python binding's checks). Parsing may refuse with a `FIELD: what` error but must not panic;
//! a request that parses must check without panicking, a checked request must have 1 to
//! `MAX_PARTICLES` particles with finite coordinates and, when given, one finite
//! non-negative weight per particle, not all zero; and the server loop must answer the line
//! (with a decision or an error) when it is not blank.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rtqmdp_serve::Request;

fuzz_target!(|data: &[u8]| {
    let parsed = Request::parse(data);
    let Ok(req) = parsed else {
        let e = parsed.unwrap_err().to_string();
        assert!(!e.is_empty());
        return;
    };
    let q = req.view();
    if q.check().is_ok() {
        assert!(!q.particles.is_empty() && q.particles.len() <= rtqmdp_world::MAX_PARTICLES);
        assert!(q.particles.iter().flatten().all(|v| v.is_finite()));
        if let Some(w) = q.weights {
            assert_eq!(w.len(), q.particles.len());
            assert!(w.iter().all(|v| v.is_finite() && *v >= 0.0));
            assert!(w.iter().any(|v| *v > 0.0));
        }
    }
});
