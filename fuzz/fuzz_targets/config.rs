//! Fuzz target `config`: arbitrary UTF-8 as a keeper, return-to-goal and world TOML
//! configuration, loaded the way the CLI loads them (`parse_toml`, then the checks, then — for
//! grids small enough to build in milliseconds — the task itself, transition tables included).
//! Parsing and checking may fail with an error but must never panic; a configuration that
//! parses must serialise back to TOML that parses to the same configuration.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rtqmdp_tasks::config::{AxisConfig, TransitionConfig};
use rtqmdp_tasks::{KeeperConfig, KeeperTask, ReturnConfig, ReturnTask, parse_toml};
use rtqmdp_world::WorldConfig;
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Largest number of states of a task built in the fuzz loop (enough for a ball grid of
/// 65,536 cells over a single pose cell, past the 16-bit ball-cell index).
const MAX_STATES: usize = 100_000;
/// Largest number of Monte Carlo draws (cells × actions × samples) of a task built in the loop.
const MAX_DRAWS: usize = 200_000;
/// Samples per cell are capped at this in the loop (the checks do not depend on the count).
const MAX_SAMPLES: usize = 8;

/// `serialise(parse(serialise(c))) == serialise(c)`: what `rtqmdp config show` prints loads
/// back as the same configuration (compared as text so that NaN compares equal to itself).
fn round_trip<T: Serialize + DeserializeOwned>(c: &T) {
    let Ok(text) = toml::to_string_pretty(c) else { return };
    let back: T = parse_toml(&text, "round trip").unwrap_or_else(|e| panic!("serialised config does not parse: {e}\n{text}"));
    let again = toml::to_string_pretty(&back).expect("serialises twice");
    assert_eq!(text, again, "round trip changed the configuration");
}

/// Cells of an axis, or `None` when the axis is invalid.
fn cells(a: &AxisConfig, periodic: bool) -> Option<usize> {
    a.to_axis("a", "a", periodic).ok().map(|a| a.count)
}

fn capped(t: &TransitionConfig) -> TransitionConfig {
    TransitionConfig { pose_samples: t.pose_samples.min(MAX_SAMPLES), ball_samples: t.ball_samples.min(MAX_SAMPLES), seed: t.seed }
}

fn keeper(text: &str) {
    let Ok(c) = parse_toml::<KeeperConfig>(text, "fuzz.toml") else { return };
    round_trip(&c);
    if c.world.check().is_err() {
        return;
    }
    let g = &c.grid;
    let (Some(nx), Some(ny), Some(nt), Some(nr), Some(np)) =
        (cells(&g.x, false), cells(&g.y, false), cells(&g.theta, true), cells(&g.r, false), cells(&g.phi, false))
    else {
        // an invalid axis: the build refuses it before any sampling
        let _ = KeeperTask::new(KeeperConfig { transitions: capped(&c.transitions), ..c });
        return;
    };
    let m = c.world.actions.len();
    let t = capped(&c.transitions);
    let states = nx.saturating_mul(ny).saturating_mul(nt).saturating_mul(nr.saturating_mul(np).saturating_add(1));
    let draws = nt.saturating_mul(m).saturating_mul(t.pose_samples).saturating_add(nr.saturating_mul(np).saturating_mul(m).saturating_mul(t.ball_samples));
    if states <= MAX_STATES && draws <= MAX_DRAWS {
        let _ = KeeperTask::new(KeeperConfig { transitions: capped(&c.transitions), ..c });
    }
}

fn return_goal(text: &str) {
    let Ok(c) = parse_toml::<ReturnConfig>(text, "fuzz.toml") else { return };
    round_trip(&c);
    if c.world.check().is_err() {
        return;
    }
    let g = &c.grid;
    let (Some(nx), Some(ny), Some(nt)) = (cells(&g.x, false), cells(&g.y, false), cells(&g.theta, true)) else {
        let _ = ReturnTask::new(ReturnConfig { transitions: capped(&c.transitions), ..c });
        return;
    };
    let states = nx.saturating_mul(ny).saturating_mul(nt);
    let draws = nt.saturating_mul(c.world.actions.len()).saturating_mul(capped(&c.transitions).pose_samples);
    if states <= MAX_STATES && draws <= MAX_DRAWS {
        let _ = ReturnTask::new(ReturnConfig { transitions: capped(&c.transitions), ..c });
    }
}

fn world(text: &str) {
    let Ok(c) = parse_toml::<WorldConfig>(text, "fuzz.toml") else { return };
    round_trip(&c);
    if let Ok(w) = c.check() {
        assert_eq!(format!("{:?}", w.config()), format!("{c:?}"), "the checked world keeps its configuration");
    }
}

fuzz_target!(
    init: {
        // The builds sample in parallel; one thread keeps the fuzzer off the other core.
        let _ = rayon::ThreadPoolBuilder::new().num_threads(1).build_global();
    },
    |data: &[u8]| {
        let Ok(text) = std::str::from_utf8(data) else { return };
        keeper(text);
        return_goal(text);
        world(text);
    }
);
