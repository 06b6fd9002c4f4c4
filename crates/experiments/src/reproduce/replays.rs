//! The replay pages and the Fig. 6 drawings of `reproduce` (telling runs rerun with a
//! recorder; being seeded, they are the same runs).

#![allow(clippy::wildcard_imports)]
use super::*;

/// The matches for the report.
pub(super) struct MatchPart<'a> {
    pub(super) results: &'a [MatchResult],
    pub(super) maps: &'a [String],
    pub(super) cfg: &'a MatchConfig,
    pub(super) seeds: usize,
    pub(super) variants: Option<&'a [crate::match_sensitivity::VariantResult]>,
}

/// One replay page written by [`write_replays`].
pub(super) struct Replay {
    pub(super) label: String,
    pub(super) what: String,
    /// The command that replays the same run (empty when there is none).
    pub(super) command: String,
    pub(super) file: String,
    pub(super) steps: usize,
    pub(super) bytes: usize,
}

/// Particles kept per step in the replays (every k-th of the belief).
pub(super) const REPLAY_PARTICLES: usize = 300;

/// Replays of telling runs into `out/replays/`: real-time Q_MDP's slowest §3.4 trial under
/// uniform MCL (a failure if it has any), the baseline trial with the most collisions, and
/// Fig. 6(a) at the largest Δ. The runs are rerun with a recorder; being seeded, they are the
/// same runs.
#[allow(clippy::too_many_arguments)]
pub(super) fn write_replays(
    return_config: Option<&Path>,
    rsolved: Solved<'_, ReturnTask>,
    rworld: &rtqmdp_world::World,
    results: &[TrialResult],
    trial: &TrialConfig,
    ksolved: Solved<'_, KeeperTask>,
    kworld: &rtqmdp_world::World,
    panels_a: &[fig6::Fig6Spec],
    (match_cfg, match_seed): (&MatchConfig, u64),
    out: &Path,
) -> Result<Vec<Replay>> {
    use crate::episode::EpisodeRecorder;
    let dir = out.join("replays");
    std::fs::create_dir_all(&dir).map_err(io_error(&dir))?;
    let mut picks: Vec<(String, &TrialResult)> = Vec::new();
    let slowest = results
        .iter()
        .filter(|t| t.spec.method == Method::RTQMDP && t.spec.filter == FilterKind::UNIFORM)
        .max_by(|a, b| {
            (!a.reached, a.time_s)
                .partial_cmp(&(!b.reached, b.time_s))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
    if let Some(t) = slowest {
        picks.push(("rtqmdp-slowest".into(), t));
    }
    let crashing = results
        .iter()
        .filter(|t| t.spec.method != Method::RTQMDP)
        .max_by_key(|t| (t.collisions, !t.reached));
    if let Some(t) = crashing {
        picks.push(("baseline-most-collisions".into(), t));
    }
    let mut written = Vec::new();
    for (label, t) in picks {
        let s = t.spec;
        let what = format!(
            "§3.4, {} with {} MCL, start {} ({}, {}, {}°), seed {}: {} after {:.1} s, {} collisions",
            s.method.as_str(),
            s.filter.name(),
            s.start_index,
            s.start.0,
            s.start.1,
            s.start.2,
            s.seed,
            if t.reached { "in the goal" } else { "not in" },
            t.time_s,
            t.collisions
        );
        let mut rec = EpisodeRecorder::new(rworld, what.clone(), REPLAY_PARTICLES);
        return_trials::run_trial_with(rsolved, rworld, &s, trial, &mut [&mut rec])?;
        let command = PAPER_STARTS
            .iter()
            .position(|&p| p == s.start)
            .map_or(String::new(), |i| {
                format!(
                    "rtqmdp replay --trial {i} --seed {} --method {} --filter {} --particles {} --max-steps {} --policy {}{}",
                    s.seed,
                    s.method.as_str(),
                    s.filter.name(),
                    trial.particles,
                    trial.max_steps,
                    out.join("return").display(),
                    return_config.map_or(String::new(), |c| format!(" --config {}", c.display()))
                )
            });
        written.push(write_replay(&dir, &label, &what, command, rec.finish())?);
    }
    if let Some(spec) = panels_a.iter().max_by(|a, b| a.delta.total_cmp(&b.delta)) {
        let what = format!(
            "Fig. 6(a), Δ = {} mm, {} particles, from ({}, {}, {}°)",
            spec.delta, trial.particles, spec.start.0, spec.start.1, spec.start.2
        );
        let mut rec = EpisodeRecorder::new(kworld, what.clone(), REPLAY_PARTICLES);
        fig6::run_with(
            ksolved,
            kworld,
            spec,
            trial.particles,
            &mut |_| {},
            &mut [&mut rec],
        )?;
        let label = format!("fig6a-delta-{}", spec.delta);
        written.push(write_replay(
            &dir,
            &label,
            &what,
            String::new(),
            rec.finish(),
        )?);
    }
    // the first minutes of real-time Q_MDP's first match (seeded: the same run as in the table)
    let log = keeper_match::record_replay(
        ksolved,
        kworld,
        MatchMethod::RTQMDP,
        match_seed,
        match_cfg,
        |m| format!("§3.3 match, real-time Q_MDP, seed {match_seed}: the first {m} min"),
        REPLAY_PARTICLES,
    )?;
    let (what, minutes) = (
        log.title.clone(),
        match_cfg.minutes.min(keeper_match::REPLAY_MINUTES),
    );
    written.push(write_replay(
        &dir,
        "match-rtqmdp",
        &what,
        format!(
            "rtqmdp match --methods rtqmdp --seeds 1 --seed {match_seed} --minutes {minutes} --particles {} --replays --policy {}",
            match_cfg.particles,
            out.join("keeper").display()
        ),
        log,
    )?);
    Ok(written)
}

pub(super) fn write_replay(
    dir: &Path,
    label: &str,
    what: &str,
    command: String,
    log: crate::episode::EpisodeLog,
) -> Result<Replay> {
    let page = crate::replay::html(&log)?;
    let file = format!("{label}.html");
    rtqmdp_policy::write_bytes_atomically(&dir.join(&file), page.as_bytes())?;
    Ok(Replay {
        label: label.to_string(),
        what: what.to_string(),
        command,
        file: format!("replays/{file}"),
        steps: log.steps.len(),
        bytes: page.len(),
    })
}

pub(super) fn draw_fig6(world: &rtqmdp_world::World, runs: &[Fig6Run], out: &Path) -> Result<()> {
    let start = runs
        .iter()
        .find(|r| r.spec.panel == 'a')
        .map_or((f64::NAN, f64::NAN, f64::NAN), |r| r.spec.start);
    let mut a = FieldPlot::new(
        world,
        &format!(
            "Fig. 6(a): into the goal from ({:.0}, {:.0}, {:.0}) for several belief widths",
            start.0, start.1, start.2
        ),
    );
    a.zoom((1300.0, 2500.0), (-1400.0, 700.0))
        .width(800)
        .arrow_length(70.0);
    for r in runs.iter().filter(|r| r.spec.panel == 'a') {
        let steps = r
            .steps_to_goal
            .map_or("not in".to_string(), |s| format!("{s} steps"));
        a.add_trajectory_with_arrows(&r.poses, &format!("Δ = {} mm: {steps}", r.spec.delta), 4);
    }
    a.save_png(out.join("fig6a.png"))?;
    a.save_svg(out.join("fig6a.svg"))?;
    for r in runs.iter().filter(|r| r.spec.panel != 'a') {
        let (sx, sy, st) = r.spec.start;
        let title = format!(
            "Fig. 6({}): {} steps from ({sx}, {sy}, {st}), Δ = {} mm",
            r.spec.panel,
            r.poses.len() - 1,
            r.spec.delta
        );
        let mut p = FieldPlot::new(world, &title);
        p.zoom((1300.0, 2500.0), (-900.0, 900.0))
            .width(700)
            .arrow_length(60.0);
        p.add_trajectory_with_arrows(&r.poses, "true pose", 6);
        p.save_png(out.join(format!("fig6{}.png", r.spec.panel)))?;
        p.save_svg(out.join(format!("fig6{}.svg", r.spec.panel)))?;
    }
    Ok(())
}

pub(super) type Means =
    std::collections::BTreeMap<(&'static str, &'static str), (Option<f64>, usize, usize)>;
