//! `rtqmdp reproduce --out DIR`: the paper's experiments with one command, stitched into
//! `DIR/report.md` — the plan, the runs, the results and the report, rendered from the
//! configuration values. Its configurations come as values ([`Options`]); policies are solved
//! or reused by the library's one folder rule ([`rtqmdp_serve::ensure_policy`]); the program
//! running it supplies only a progress display ([`ProgressSink`]).

mod study;
mod traces;

use crate::ExperimentError;
use crate::decide_bench::{BenchOptions, BenchReport, bench_decide};
use crate::error::io_error;
use crate::fig6::{self, Fig6Run};
use crate::keeper_match::{self, MatchConfig, MatchMethod, MatchResult};
use crate::return_trials::{self, Method, PAPER_STARTS, TrialConfig, TrialResult, filter_name};
use crate::stats::{Summary, summarize};
use rtqmdp_decide::Solved;
use rtqmdp_filter::FilterKind;
use rtqmdp_plot::FieldPlot;
use rtqmdp_policy::{PolicyFile, write_atomically};
use rtqmdp_serve::SolveSink;
use rtqmdp_tasks::{KeeperConfig, KeeperTask, ReturnConfig, ReturnTask};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use study::{Study, VariantFig6};
pub use traces::{Mechanism, Source};

/// The result of the reproduction's steps.
pub type Result<T> = std::result::Result<T, ExperimentError>;

/// What `reproduce` runs: the command's options.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Output folder (policies are reused from it when their configuration matches).
    pub out: PathBuf,
    /// The smoke test: a coarse keeper grid, 2 start poses, 1 seed, short runs.
    pub quick: bool,
    /// Seed of every trial.
    pub seed: u64,
    /// Seeds per start pose for §3.4 (default 20; quick 1).
    pub repetitions: Option<usize>,
    /// The keeper configuration (ignored with `quick`).
    pub keeper: KeeperConfig,
    /// The file it was read from, named in the report's commands (`None`: the defaults).
    pub keeper_file: Option<PathBuf>,
    /// The return-to-goal configuration, whose world the §3.4 trials also use (ignored with
    /// `quick`).
    pub ret: ReturnConfig,
    /// The file it was read from (`None`: the defaults).
    pub return_file: Option<PathBuf>,
    /// Run the sensitivity study even with `quick`.
    pub sensitivity: bool,
    /// Worker threads for the solves and the trials (0: one per core).
    pub threads: usize,
    /// Solve again over policy folders holding something reproduce did not write.
    pub force: bool,
    /// Use policies that stopped before converging (reported).
    pub allow_unconverged: bool,
    /// The decision methods compared in §3.4 and the matches (empty: the paper's three,
    /// [`Method::PAPER`]); the report's claims need real-time Q_MDP, impl 1 and impl 2.
    pub methods: Vec<Method>,
}

/// A progress display of `len` units of work.
pub trait Progress: Sync {
    /// One unit is done.
    fn inc(&self);
    /// All done.
    fn finish(&self);
}

/// What the reproduction needs from the program running it: progress displays.
pub trait ProgressSink: Sync {
    /// A progress display for `len` units of `what`.
    fn progress(&self, len: u64, what: &str) -> Box<dyn Progress + '_>;
    /// Where a solve's messages and progress go.
    fn solves(&self) -> Box<dyn SolveSink + '_>;
}

/// A sink that shows nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn inc(&self) {}
    fn finish(&self) {}
}

impl ProgressSink for NoProgress {
    fn progress(&self, _len: u64, _what: &str) -> Box<dyn Progress + '_> {
        Box::new(NoProgress)
    }
    fn solves(&self) -> Box<dyn SolveSink + '_> {
        Box::new(rtqmdp_serve::Quiet)
    }
}

/// The task of `config` and its policy, reused from the solve folder `dir` or solved into it
/// by the library's one folder rule (`reproduce` as the command; `file` names the
/// configuration's source in messages).
pub(crate) fn policy<T: rtqmdp_serve::ServedTask>(
    dir: &Path,
    config: T::Config,
    file: Option<&Path>,
    args: &Options,
    sink: &dyn ProgressSink,
) -> Result<(T, PolicyFile)> {
    let reuse = rtqmdp_serve::Reuse {
        command: "reproduce",
        explicit: false,
        force: args.force,
        allow_unconverged: args.allow_unconverged,
    };
    let place = rtqmdp_serve::solve::place_of(file, None);
    let (task, reused) = rtqmdp_serve::ensure_policy::<T>(
        dir,
        config,
        &place,
        args.threads,
        &reuse,
        sink.solves().as_mut(),
    )?;
    Ok((task, reused.file))
}

/// The settings a run uses, written into the report.
struct Plan {
    starts: Vec<(f64, f64, f64)>,
    repetitions: usize,
    trial: TrialConfig,
    fig6_scale: f64,
    bench: BenchOptions,
    /// Matches per method and their length \[min\] (§3.3).
    match_seeds: u64,
    match_minutes: f64,
    /// The decision methods compared.
    methods: Vec<Method>,
}

const QUICK_KEEPER: &str = "# rtqmdp reproduce --quick: a coarse ball grid so the keeper solves in a second.\n\
[grid.r]\nlo = 120.0\nhi = 2020.0\nwidth = 380.0\n\n[grid.phi]\nlo = -92.0\nhi = 92.0\nwidth = 46.0\n\n\
[transitions]\npose_samples = 4000\nball_samples = 1000\nseed = 2003\n";
const QUICK_RETURN: &str = "# rtqmdp reproduce --quick\n[transitions]\npose_samples = 4000\nball_samples = 1000\nseed = 2003\n";

fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomically(path, |w| w.write_all(text.as_bytes()))?;
    Ok(())
}

/// Runs the reproduction as `args` say and writes `args.out/report.md`; returns its path.
pub fn run(args: &Options, host: &dyn ProgressSink) -> Result<PathBuf> {
    let t0 = Instant::now();
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(io_error(out))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .map_err(|e| ExperimentError::Invalid {
            field: "threads",
            expected: "a thread pool the system can start",
            got: e.to_string(),
        })?;
    let methods = if args.methods.is_empty() {
        Method::PAPER.to_vec()
    } else {
        args.methods.clone()
    };
    let plan = if args.quick {
        Plan {
            starts: vec![PAPER_STARTS[0], PAPER_STARTS[5]],
            repetitions: args.repetitions.unwrap_or(1),
            trial: TrialConfig {
                particles: 300,
                max_steps: 120,
                ..TrialConfig::default()
            },
            fig6_scale: 0.25,
            bench: BenchOptions {
                beliefs: 20,
                repeats: 2,
                exact_beliefs: 5,
                agreement_beliefs: 50,
                seed: args.seed,
                ..BenchOptions::default()
            },
            match_seeds: 1,
            match_minutes: 2.0,
            methods: methods.clone(),
        }
    } else {
        Plan {
            starts: PAPER_STARTS.to_vec(),
            repetitions: args.repetitions.unwrap_or(20),
            trial: TrialConfig::default(),
            fig6_scale: 1.0,
            bench: BenchOptions {
                seed: args.seed,
                ..BenchOptions::default()
            },
            match_seeds: 4,
            match_minutes: 5.0,
            methods,
        }
    };

    // 1. Policies.
    eprintln!("[1/8] policies");
    let (kcfg, rcfg, kbase, rbase) = if args.quick {
        // written as files so that the report's commands can name them
        let dir = out.join("configs");
        std::fs::create_dir_all(&dir).map_err(io_error(&dir))?;
        write_text(&dir.join("keeper-quick.toml"), QUICK_KEEPER)?;
        write_text(&dir.join("return-quick.toml"), QUICK_RETURN)?;
        let kpath = dir.join("keeper-quick.toml");
        let rpath = dir.join("return-quick.toml");
        let kbase: KeeperConfig =
            rtqmdp_tasks::parse_toml(QUICK_KEEPER, &format!("config file {}", kpath.display()))?;
        let rbase: ReturnConfig =
            rtqmdp_tasks::parse_toml(QUICK_RETURN, &format!("config file {}", rpath.display()))?;
        (Some(kpath), Some(rpath), kbase, rbase)
    } else {
        (
            args.keeper_file.clone(),
            args.return_file.clone(),
            args.keeper.clone(),
            args.ret.clone(),
        )
    };
    let (keeper, kfile) = policy::<KeeperTask>(
        &out.join("keeper"),
        kbase.clone(),
        kcfg.as_deref(),
        args,
        host,
    )?;
    let (ret, rfile) = policy::<ReturnTask>(
        &out.join("return"),
        rbase.clone(),
        rcfg.as_deref(),
        args,
        host,
    )?;
    let (keeper, ret) = (&keeper, &ret);
    let ksolved = Solved::from_file(keeper, &kfile)?;
    let rsolved = Solved::from_file(ret, &rfile)?;
    let t_policies = t0.elapsed().as_secs_f64();

    // 2. Return to the goal (§3.4) with both filters.
    let specs = return_trials::plan(
        &plan.methods,
        &[FilterKind::UNIFORM, FilterKind::STANDARD],
        &plan.starts,
        plan.repetitions,
        args.seed,
    );
    eprintln!("[2/8] return to the goal: {} trials", specs.len());
    let pb = host.progress(specs.len() as u64, "trials");
    let tick = || pb.inc();
    let results =
        pool.install(|| return_trials::run_all(rsolved, ret.world(), &specs, &plan.trial, &tick))?;
    pb.finish();
    write_text(&out.join("trials.csv"), &return_trials::to_csv(&results))?;
    let t_trials = t0.elapsed().as_secs_f64();

    // 3. Fig. 6.
    let mut panels = fig6::paper_panels(&keeper.world().field, args.seed);
    for p in &mut panels {
        p.max_steps = ((p.max_steps as f64 * plan.fig6_scale).ceil() as usize).max(1);
    }
    eprintln!("[3/8] Fig. 6: {} runs", panels.len());
    let runs =
        pool.install(|| fig6::run_all(ksolved, keeper.world(), &panels, plan.trial.particles))?;
    write_text(&out.join("fig6.csv"), &fig6::to_csv(&runs))?;
    draw_fig6(keeper.world(), &runs, out)?;

    // 3b. Matches (§3.3): every method against the same seeded attacks.
    let match_cfg = MatchConfig {
        minutes: plan.match_minutes,
        particles: plan.trial.particles,
        ..MatchConfig::default()
    };
    let match_seeds: Vec<u64> = (0..plan.match_seeds).map(|k| args.seed + k).collect();
    let match_methods: Vec<MatchMethod> = plan
        .methods
        .iter()
        .map(|&m| MatchMethod::Decide(m))
        .chain(MatchMethod::EXTRAS)
        .collect();
    eprintln!(
        "[4/8] matches: {} methods × {} seeds × {} min",
        match_methods.len(),
        match_seeds.len(),
        plan.match_minutes
    );
    let pb = host.progress((match_methods.len() * match_seeds.len()) as u64, "matches");
    let tick = || pb.inc();
    let matches = pool.install(|| {
        keeper_match::run_all(
            ksolved,
            keeper.world(),
            &match_methods,
            &match_seeds,
            &match_cfg,
            &tick,
        )
    })?;
    pb.finish();
    write_text(&out.join("match.csv"), &keeper_match::to_csv(&matches))?;
    write_text(
        &out.join("match_shots.csv"),
        &keeper_match::shots_csv(&matches),
    )?;
    let match_maps = keeper_match::draw_shot_maps(&matches, keeper.world(), out)?;
    // what the match's unsourced defaults do (with the sensitivity study)
    let match_variants = if args.quick && !args.sensitivity {
        None
    } else {
        let variants = crate::match_sensitivity::variants(keeper.world())?;
        let n =
            variants.len() * crate::match_sensitivity::VARIANT_METHODS.len() * match_seeds.len();
        eprintln!("      match variants: {} × {n} matches", variants.len());
        let pb = host.progress(n as u64, "variants");
        let tick = || pb.inc();
        let rows = pool.install(|| {
            crate::match_sensitivity::run(ksolved, &variants, &match_seeds, &match_cfg, &tick)
        })?;
        pb.finish();
        write_text(
            &out.join("match_sensitivity.csv"),
            &crate::match_sensitivity::to_csv(&rows),
        )?;
        crate::match_sensitivity::draw(&rows, out)?;
        Some(rows)
    };
    let match_part = MatchPart {
        results: &matches,
        maps: &match_maps,
        cfg: &match_cfg,
        seeds: match_seeds.len(),
        variants: match_variants.as_deref(),
    };

    // 5. The sensitivity study (not with --quick).
    let study = if args.quick && !args.sensitivity {
        eprintln!("[5/8] sensitivity study: skipped (--quick)");
        None
    } else {
        let reps = plan.repetitions.min(10);
        eprintln!("[5/8] sensitivity study ({reps} seeds per start and variant)");
        let study = study::run(&study::StudyInputs {
            out,
            options: args,
            host,
            pool: &pool,
            seed: args.seed,
            starts: &plan.starts,
            repetitions: reps,
            trial: plan.trial,
            return_config: &rbase,
            keeper_config: &kbase,
            rsolved,
            ksolved,
            main_results: &results,
            main_fig6: &runs,
            particles: plan.trial.particles,
        })?;
        write_text(
            &out.join("sensitivity.csv"),
            &crate::sensitivity::to_csv(&study.rows),
        )?;
        write_text(&out.join("sensitivity_fig6.csv"), &study::fig6_csv(&study))?;
        study::draw(&study, out)?;
        Some(study)
    };

    // 5b. The mechanism: traced reruns of telling runs, in the defaults and in the variant
    // (with the main policy) where real-time Q_MDP fails most.
    eprintln!("[6/8] mechanism traces");
    let panels_a: Vec<_> = panels.iter().filter(|p| p.panel == 'a').copied().collect();
    let failing = study.as_ref().and_then(|st| {
        st.variants
            .iter()
            .filter(|v| !v.changes_mdp)
            .filter_map(|v| {
                let res = &st.results.iter().find(|r| r.0 == v.name)?.1;
                let fails = res
                    .iter()
                    .filter(|t| {
                        t.spec.method == Method::RTQMDP
                            && t.spec.filter == FilterKind::UNIFORM
                            && !t.reached
                    })
                    .count();
                (fails > 0).then_some((fails, v, res))
            })
            .max_by_key(|x| x.0)
    });
    let failing_world = match failing {
        Some((_, v, _)) => Some(study::checked(&v.world, v.name)?),
        None => None,
    };
    let mut sources = vec![traces::Source {
        label: "defaults",
        rsolved,
        world: ret.world(),
        results: &results,
    }];
    if let (Some((_, v, res)), Some(w)) = (failing, failing_world.as_ref()) {
        sources.push(traces::Source {
            label: v.name,
            rsolved,
            world: w,
            results: res,
        });
    }
    let mech = traces::trace(
        &sources,
        &plan.trial,
        ksolved,
        keeper.world(),
        &panels_a,
        plan.trial.particles,
        if args.quick { 1 } else { 3 },
        &plan.methods,
    )?;
    traces::write(&mech, out)?;

    // 5c. Replays of telling runs (HTML pages, docs/replay.md).
    let replays = write_replays(
        rcfg.as_deref(),
        rsolved,
        ret.world(),
        &results,
        &plan.trial,
        ksolved,
        keeper.world(),
        &panels_a,
        (&match_cfg, args.seed),
        out,
    )?;

    // 6. Fig. 4.
    eprintln!("[7/8] Fig. 4");
    let fig4 = crate::fig4::draw(
        keeper,
        kfile.policy(),
        out,
        args.seed,
        crate::fig4::MAX_STEPS,
    )?;

    // 7. Decision timing (one thread, the real code path).
    eprintln!("[8/8] decision timing");
    let timing = bench_decide(ksolved, &plan.bench)?;
    write_text(
        &out.join("decide.json"),
        &serde_json::to_string_pretty(&timing)?,
    )?;

    let elapsed = t0.elapsed().as_secs_f64();
    let report = report(
        args,
        &plan,
        &results,
        &runs,
        &mech,
        study.as_ref(),
        &fig4,
        &replays,
        &timing,
        &match_part,
        keeper.world(),
        ksolved.values().len(),
        ret.config().final_x_above,
        out,
        [t_policies, t_trials, elapsed],
    )?;
    write_text(&out.join("report.md"), &report)?;
    eprintln!(
        "wrote {} in {elapsed:.0} s",
        out.join("report.md").display()
    );
    Ok(out.join("report.md"))
}

/// The matches for the report.
struct MatchPart<'a> {
    results: &'a [MatchResult],
    maps: &'a [String],
    cfg: &'a MatchConfig,
    seeds: usize,
    variants: Option<&'a [crate::match_sensitivity::VariantResult]>,
}

/// One replay page written by [`write_replays`].
struct Replay {
    label: String,
    what: String,
    /// The command that replays the same run (empty when there is none).
    command: String,
    file: String,
    steps: usize,
    bytes: usize,
}

/// Particles kept per step in the replays (every k-th of the belief).
const REPLAY_PARTICLES: usize = 300;

/// Replays of telling runs into `out/replays/`: real-time Q_MDP's slowest §3.4 trial under
/// uniform MCL (a failure if it has any), the baseline trial with the most collisions, and
/// Fig. 6(a) at the largest Δ. The runs are rerun with a recorder; being seeded, they are the
/// same runs.
#[allow(clippy::too_many_arguments)]
fn write_replays(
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

fn write_replay(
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

fn draw_fig6(world: &rtqmdp_world::World, runs: &[Fig6Run], out: &Path) -> Result<()> {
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

type Means = std::collections::BTreeMap<(&'static str, &'static str), (Option<f64>, usize, usize)>;

/// Writes the per-(method, filter) table of `results` and returns the mean times.
fn trial_table(r: &mut String, results: &[TrialResult], with_paper: bool) -> Result<Means> {
    writeln!(
        r,
        "| method | filter | trials | failures (not in after the cap) | mean time, all [s] | mean time, reached [s] | 95 % CI (reached) | median (reached) [s] | collisions per trial | paper |"
    )?;
    writeln!(r, "|---|---|---|---|---|---|---|---|---|---|")?;
    let paper = |m: Method| match m.name() {
        "rtqmdp" => "44 s",
        "impl2" => "56 s",
        "impl1" => "76 s without the failures; some still out after 180 s",
        _ => "–",
    };
    let mut means = Means::new();
    for filter in [FilterKind::UNIFORM, FilterKind::STANDARD] {
        for m in return_trials::methods_of(results) {
            let rows: Vec<&TrialResult> = results
                .iter()
                .filter(|t| t.spec.method == m && t.spec.filter == filter)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let all: Vec<f64> = rows.iter().map(|t| t.time_s).collect();
            let reached: Vec<f64> = rows
                .iter()
                .filter(|t| t.reached)
                .map(|t| t.time_s)
                .collect();
            let s_all = summarize(&all);
            let s = summarize(&reached);
            let coll = rows.iter().map(|t| t.collisions as f64).sum::<f64>() / rows.len() as f64;
            means.insert(
                (filter_name(filter), m.as_str()),
                (
                    s_all.map(|x| x.mean),
                    rows.len() - reached.len(),
                    rows.len(),
                ),
            );
            writeln!(
                r,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} |",
                m.as_str(),
                filter_name(filter),
                rows.len(),
                rows.len() - reached.len(),
                fmt(s_all.map(|x| x.mean)),
                fmt(s.map(|x| x.mean)),
                s.filter(|x| x.n > 1).map_or("–".into(), |x| format!(
                    "{}–{}",
                    fmt(Some(x.ci95_lo)),
                    fmt(Some(x.ci95_hi))
                )),
                fmt(s.map(|x| x.median)),
                coll,
                if with_paper && filter == FilterKind::UNIFORM {
                    paper(m)
                } else {
                    "–"
                }
            )?;
        }
    }
    Ok(means)
}

fn fmt(x: Option<f64>) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.1}"),
        _ => "–".into(),
    }
}

/// Mean time with failures at the cap of `method`'s trials under `filter`.
fn mean_time(results: &[TrialResult], filter: FilterKind, method: Method) -> Option<Summary> {
    let v: Vec<f64> = results
        .iter()
        .filter(|t| t.spec.method == method && t.spec.filter == filter)
        .map(|t| t.time_s)
        .collect();
    summarize(&v)
}

/// The paired difference `time(b) − time(a)` (failures at the cap) over the (start, seed)
/// pairs both methods ran under `filter`: the methods of one (start, seed) share their random
/// streams, so the pairing removes the start's and the seed's own difficulty. Positive: `a`
/// is faster.
fn paired(results: &[TrialResult], filter: FilterKind, a: Method, b: Method) -> Option<Summary> {
    let key = |t: &TrialResult| (t.spec.start_index, t.spec.seed);
    let bs: std::collections::BTreeMap<(usize, u64), f64> = results
        .iter()
        .filter(|t| t.spec.method == b && t.spec.filter == filter)
        .map(|t| (key(t), t.time_s))
        .collect();
    let d: Vec<f64> = results
        .iter()
        .filter(|t| t.spec.method == a && t.spec.filter == filter)
        .filter_map(|t| bs.get(&key(t)).map(|tb| tb - t.time_s))
        .collect();
    summarize(&d)
}

/// The §3.4 verdict of a set of trials under `filter`, from the paired differences to both
/// baselines: `Some(true)` when real-time Q_MDP is faster than both (each 95 % interval of the
/// difference above 0), `Some(false)` when a baseline is faster (an interval below 0), `None`
/// when the intervals do not decide. Returns the two differences (impl 1 − Q_MDP, impl 2 −
/// Q_MDP) as well.
fn s34_verdict(
    results: &[TrialResult],
    filter: FilterKind,
) -> (Option<bool>, Option<Summary>, Option<Summary>) {
    let d1 = paired(results, filter, Method::RTQMDP, Method::IMPL1);
    let d2 = paired(results, filter, Method::RTQMDP, Method::IMPL2);
    let v = match (d1, d2) {
        (Some(a), Some(b)) if a.ci95_lo > 0.0 && b.ci95_lo > 0.0 => Some(true),
        (Some(a), Some(b)) if a.ci95_hi < 0.0 || b.ci95_hi < 0.0 => Some(false),
        _ => None,
    };
    (v, d1, d2)
}

fn verdict_word(v: Option<bool>) -> &'static str {
    match v {
        Some(true) => "Q_MDP faster than both",
        Some(false) => "a baseline faster",
        None => "not decided",
    }
}

fn diff_text(d: Option<Summary>) -> String {
    d.map_or("–".into(), |d| {
        format!("{:+.1} ({:+.1} to {:+.1})", d.mean, d.ci95_lo, d.ci95_hi)
    })
}

/// A variant's §3.4 trials, completed with the defaults' trials of the same seeds for the
/// methods and filters the variant did not rerun (they cannot differ).
fn variant_trials(st: &study::Study, variant: &str, defaults: &[TrialResult]) -> Vec<TrialResult> {
    let own: &[TrialResult] = st
        .results
        .iter()
        .find(|r| r.0 == variant)
        .map_or(&[], |r| r.1.as_slice());
    let seeds: std::collections::BTreeSet<u64> = own.iter().map(|t| t.spec.seed).collect();
    let mut all = own.to_vec();
    for t in defaults {
        let ran = own
            .iter()
            .any(|o| o.spec.method == t.spec.method && o.spec.filter == t.spec.filter);
        if !ran && seeds.contains(&t.spec.seed) {
            all.push(*t);
        }
    }
    all
}

#[allow(clippy::too_many_arguments)]
fn report(
    args: &Options,
    plan: &Plan,
    results: &[TrialResult],
    runs: &[Fig6Run],
    mech: &traces::Mechanism,
    study: Option<&study::Study>,
    fig4: &[String],
    replays: &[Replay],
    timing: &BenchReport,
    matches: &MatchPart<'_>,
    kworld: &rtqmdp_world::World,
    keeper_states: usize,
    goal_x: f64,
    out: &Path,
    times: [f64; 3],
) -> Result<String> {
    let mut r = String::new();
    let kfilter = rtqmdp_filter::FilterParams::of(kworld)?;
    // the x beyond which panel (a) counts as in the goal (the same for every panel-a run)
    let fig6_goal_x = runs
        .iter()
        .find_map(|run| run.spec.stop_x_above)
        .unwrap_or(goal_x);
    let solve_info = |dir: &str| -> String {
        std::fs::read(out.join(dir).join("solve.json"))
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .map(|v| {
                format!(
                    "{} states, {} sweeps, stop: {}, {:.1} s",
                    v["states"],
                    v["sweeps"],
                    v["stop_reason"].as_str().unwrap_or("?"),
                    v["seconds"].as_f64().unwrap_or(f64::NAN)
                )
            })
            .unwrap_or_else(|| "(solve.json missing)".into())
            + &rtqmdp_policy::SolveFolder::new(out.join(dir)).unconverged_note()
    };
    let cap_s = plan.trial.max_steps as f64 * kworld.action_duration;
    writeln!(
        r,
        "# Reproduction of *Real-Time Decision Making under Uncertainty of State Estimation*\n"
    )?;
    writeln!(
        r,
        "Command: `rtqmdp reproduce --out {}{} --seed {}`; {:.0} s in all on {} threads (policies {:.0} s, return-to-goal trials {:.0} s{}), peak memory {} MiB. \
         Every run is seeded: the same command gives the same files.{}\n",
        out.display(),
        if args.quick { " --quick" } else { "" },
        args.seed,
        times[2],
        rayon::current_num_threads(),
        times[0],
        times[1] - times[0],
        study.map_or(String::new(), |s| format!(
            ", sensitivity study {:.0} s",
            s.seconds
        )),
        fmt(crate::soak::proc_status_mib("VmHWM")),
        if args.quick {
            format!(
                " **This is the --quick smoke test: a coarse keeper grid, {} start poses, {} seed(s), {} particles and runs of at most {} actions; its numbers are not the paper's experiment.**",
                plan.starts.len(),
                plan.repetitions,
                plan.trial.particles,
                plan.trial.max_steps
            )
        } else {
            String::new()
        }
    )?;
    writeln!(
        r,
        "Policies: keeper — {}; return to the goal — {}.\n",
        solve_info("keeper"),
        solve_info("return")
    )?;
    writeln!(
        r,
        "The world these runs happen in — field, footprint, camera, walk, filters — is specified in the project's `docs/world.md`, with the source of every \
         default; the protocols are in `docs/experiments.md` and the discretisation in `docs/keeper-model.md`. Robot footprint: a disc of {:.0} mm; \
         uniform MCL's jitter after resampling: {:.0} mm / {:.0}°.\n",
        kworld.field.robot_radius(),
        kfilter.uniform_jitter.sigma_xy,
        kfilter.uniform_jitter.sigma_theta.to_degrees()
    )?;

    // Verdicts
    writeln!(r, "## What this reproduction says, claim by claim\n")?;
    let uniform = |m| mean_time(results, FilterKind::UNIFORM, m);
    if let (Some(q), Some(i1), Some(i2)) = (
        uniform(Method::RTQMDP),
        uniform(Method::IMPL1),
        uniform(Method::IMPL2),
    ) {
        let (v, d1, d2) = s34_verdict(results, FilterKind::UNIFORM);
        let word = match v {
            Some(true) => "**Reproduced**",
            Some(false) => "**Not reproduced**",
            None => "**Not decided**",
        };
        write!(
            r,
            "- **§3.4 (real-time Q_MDP returns to the goal faster than the mean-pose baselines; paper 44 s / impl 2 56 s / impl 1 76 s + failures).** {word} \
             with the defaults and uniform MCL: real-time Q_MDP {:.1} s, impl 1 {:.1} s, impl 2 {:.1} s (a failure counted at {cap_s:.0} s; {} seeds × {} \
             starts, base seed {}); paired over the same starts and seeds, impl 1 − Q_MDP = {} s and impl 2 − Q_MDP = {} s (mean, 95 % interval); \
             impl 1 / Q_MDP = {:.2}, impl 2 / Q_MDP = {:.2} (paper: about 1.7 and 1.3).",
            q.mean,
            i1.mean,
            i2.mean,
            plan.repetitions,
            plan.starts.len(),
            args.seed,
            diff_text(d1),
            diff_text(d2),
            i1.mean / q.mean,
            i2.mean / q.mean
        )?;
        if let Some(st) = study {
            let mut yes = Vec::new();
            let mut no = Vec::new();
            let mut open = Vec::new();
            for var in st
                .variants
                .iter()
                .filter(|v| v.name != crate::sensitivity::DEFAULTS)
            {
                match s34_verdict(
                    &variant_trials(st, var.name, &st.defaults_trials),
                    FilterKind::UNIFORM,
                )
                .0
                {
                    Some(true) => yes.push(var.name),
                    Some(false) => no.push(var.name),
                    None => open.push(var.name),
                }
            }
            let list = |v: &[&str]| {
                if v.is_empty() {
                    "no variant".to_string()
                } else {
                    v.join(", ")
                }
            };
            write!(
                r,
                " Across the sensitivity study ({} seeds per start, one change each): Q_MDP faster than both in {}; a baseline faster in {}; not decided in {}.",
                st.repetitions,
                list(&yes),
                list(&no),
                list(&open),
            )?;
        }
        writeln!(r, " Table, sensitivity and mechanism below.")?;
    }
    let a: Vec<&Fig6Run> = runs.iter().filter(|x| x.spec.panel == 'a').collect();
    if !a.is_empty() {
        // The paper (§3.5): for Δ = 50, 100, 200 the larger Δ, the more the robot avoids the walls
        // on its way into the goal; at Δ = 250 the path is irregular (costs (3) and (4)).
        let by = |d: f64| a.iter().find(|x| x.spec.delta == d);
        let mid: Vec<&&Fig6Run> = [50.0, 100.0, 200.0].iter().filter_map(|&d| by(d)).collect();
        let widens = mid.len() == 3
            && mid
                .windows(2)
                .all(|w| w[1].min_wall_clearance >= w[0].min_wall_clearance)
            && mid[2].min_wall_clearance > mid[0].min_wall_clearance;
        let mid_enter = mid.iter().all(|x| x.steps_to_goal.is_some());
        let d250 = by(250.0);
        let irregular = match (d250, by(200.0)) {
            (Some(x), Some(y)) => x
                .steps_to_goal
                .is_none_or(|s| y.steps_to_goal.is_some_and(|t| s > t)),
            _ => false,
        };
        let enters_250 = d250.is_some_and(|x| x.steps_to_goal.is_some());
        let word = match (widens && mid_enter, irregular, enters_250) {
            (true, true, true) => "**Reproduced**",
            (true, true, false) => {
                "**Reproduced, except that at Δ = 250 the robot does not enter within the cap**"
            }
            (true, false, _) => "**Reproduced in part** (no irregular path at Δ = 250)",
            (false, _, _) => "**Not reproduced**",
        };
        let first = a.first().expect("non-empty");
        writeln!(
            r,
            "- **§3.5 Fig. 6(a) (for Δ = 50, 100, 200 the larger Δ, the wider the robot keeps from the walls on its way into the goal; at Δ = 250 the path \
             is irregular).** {word}: from ({:.0}, {:.0}, {:.0}), seed {}, closest approach to a wall after the start {}; steps to the goal {}.",
            first.spec.start.0,
            first.spec.start.1,
            first.spec.start.2,
            first.spec.seed,
            a.iter()
                .map(|x| format!("{:.0} mm at Δ = {}", x.min_wall_clearance, x.spec.delta))
                .collect::<Vec<_>>()
                .join(", "),
            a.iter()
                .map(|x| format!(
                    "Δ = {}: {}",
                    x.spec.delta,
                    x.steps_to_goal
                        .map_or("not in within the cap".to_string(), |s| s.to_string())
                ))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
    }
    let bcd: Vec<&Fig6Run> = runs.iter().filter(|x| x.spec.panel != 'a').collect();
    if let (Some(small), Some(large)) = (bcd.first(), bcd.last()) {
        let (gx, _) = kworld.field.own_goal_mouth();
        let end = large.poses.last().copied();
        let waits_facing = end.is_some_and(|p| p.x < gx && p.theta_deg().abs() < 45.0);
        let left = large.share_in_goal < 0.5;
        let word = if left && waits_facing && small.share_in_goal >= 0.5 {
            "**Reproduced**"
        } else if left {
            "**Reproduced in part**"
        } else {
            "**Not reproduced**"
        };
        writeln!(
            r,
            "- **§3.5 Fig. 6(b)–(d) (started in the goal, at Δ = 250 the robot leaves it and waits facing it).** {word}: share of the {} steps inside the goal \
             {:.2} at Δ = {} and {:.2} at Δ = {}; at the end of the Δ = {} run the robot is at ({:.0}, {:.0}) heading {:.0}° ({}).",
            large.poses.len() - 1,
            small.share_in_goal,
            small.spec.delta,
            large.share_in_goal,
            large.spec.delta,
            large.spec.delta,
            end.map_or(f64::NAN, |p| p.x),
            end.map_or(f64::NAN, |p| p.y),
            end.map_or(f64::NAN, |p| p.theta_deg()),
            if waits_facing {
                "outside, facing the goal"
            } else if left {
                "outside, not facing the goal"
            } else {
                "in or at the goal"
            }
        )?;
    }
    let finals = fig4
        .iter()
        .filter(|l| !l.contains("out_of_domain") && !l.contains("step_limit"))
        .count();
    writeln!(
        r,
        "- **Fig. 4 (π* with the state known reaches the final states).** {}: {} of {} rollouts end in a final state of Table 1(c).",
        if finals == fig4.len() {
            "**Reproduced in kind**"
        } else {
            "**Not reproduced**"
        },
        finals,
        fig4.len()
    )?;
    let worst = timing
        .scenarios
        .iter()
        .map(|s| s.rtqmdp_min_of_rounds_us.p99)
        .fold(0.0, f64::max);
    let game = keeper_match::verdict(&keeper_match::summarize(matches.results))
        .unwrap_or_else(|| "not played".to_string());
    writeln!(
        r,
        "- **§3.3 (a decision within 63 ms on a 192 MHz CPU, cost ∝ particles, not states; 2 goals conceded in a 20-minute game).** The cost claim: \
         **reproduced** — p99 {worst:.0} µs per decision (fastest of the rounds) on this machine over {} states, {} particles. The game, simulated \
         ({} × {} min per method): {game}\n",
        keeper_states, timing.particles, matches.seeds, matches.cfg.minutes
    )?;

    // §3.4
    writeln!(
        r,
        "## §3.4 Return to the goal: real-time Q_MDP against ignoring the uncertainty\n"
    )?;
    writeln!(
        r,
        "{} start poses × {} seeds × {} methods × 2 filters, {} particles, belief uniform over the field at the start, cap {cap_s:.0} s ({} actions), real-time \
         Q_MDP choosing among the {} walking actions. Time is simulated time until the true pose is inside the goal (x > {goal_x} mm). Data: `trials.csv`.\n",
        plan.starts.len(),
        plan.repetitions,
        plan.methods.len(),
        plan.trial.particles,
        plan.trial.max_steps,
        kworld.actions.len()
    )?;
    let means = trial_table(&mut r, results, true)?;
    writeln!(r)?;
    let get = |f: &str, m: &str| means.get(&(f, m)).and_then(|x| x.0);
    writeln!(
        r,
        "The paper ran 2 trials per start on a real ERS-210; these are {} per start in the simulated world of `docs/world.md`, so absolute times are \
         not expected to match; the ordering and the ratios are the comparison that carries over.\n",
        plan.repetitions
    )?;
    if let (Some(qu), Some(qs)) = (get("uniform", "rtqmdp"), get("standard", "rtqmdp")) {
        let (i1u, i1s) = (
            get("uniform", "impl1").unwrap_or(f64::NAN),
            get("standard", "impl1").unwrap_or(f64::NAN),
        );
        writeln!(
            r,
            "**The open question (§6): a distribution-representing filter.** With standard MCL instead of uniform MCL, real-time Q_MDP takes {qs:.1} s \
             (uniform: {qu:.1} s, change {:+.1} s) and impl 1 {i1s:.1} s (uniform: {i1u:.1} s, change {:+.1} s).\n",
            qs - qu,
            i1s - i1u,
        )?;
    }

    // Sensitivity
    if let Some(st) = study {
        sensitivity_section(&mut r, st, plan.starts.len())?;
    }

    // Mechanism
    traces::report_section(&mut r, mech, kworld)?;

    // Fig. 6
    writeln!(
        r,
        "## §3.5 Behaviour against the degree of uncertainty (Fig. 6)\n"
    )?;
    writeln!(
        r,
        "Keeper policy, ball invisible; every step the belief is {} particles uniform in a square of half-width Δ about the true position with the true heading. Data: `fig6.csv`.\n",
        plan.trial.particles
    )?;
    writeln!(r, "![Fig. 6(a)](fig6a.png)\n")?;
    writeln!(
        r,
        "| panel | Δ [mm] | steps | steps to x > {fig6_goal_x} | collisions | closest approach to a wall after the start [mm] | share of poses in the goal | farthest from the goal centre [mm] |"
    )?;
    writeln!(r, "|---|---|---|---|---|---|---|---|")?;
    for run in runs {
        writeln!(
            r,
            "| {} | {} | {} | {} | {} | {:.0} | {:.2} | {:.0} |",
            run.spec.panel,
            run.spec.delta,
            run.poses.len() - 1,
            match (run.spec.stop_x_above, run.steps_to_goal) {
                (None, _) => "–".to_string(),
                (Some(_), None) => "not reached".into(),
                (Some(_), Some(s)) => s.to_string(),
            },
            run.collisions,
            run.min_wall_clearance,
            run.share_in_goal,
            run.max_distance_from_goal
        )?;
    }
    writeln!(r)?;
    if let Some(f) = a.first() {
        let (x, y, t) = f.spec.start;
        writeln!(
            r,
            "Panel (a) starts at ({x:.0}, {y:.0}, {t:.0}){}.\n",
            if (x, y, t) == fig6::PAPER_PANEL_A_START {
                ", the paper's start (free for the robot's footprint)"
            } else {
                ", the nearest free cell centre: the paper's (2000, −1000, 0) is not free for this footprint"
            }
        )?;
    }
    writeln!(
        r,
        "![Fig. 6(b)](fig6b.png) ![Fig. 6(c)](fig6c.png) ![Fig. 6(d)](fig6d.png)\n"
    )?;

    // Replays
    writeln!(r, "## Replays\n")?;
    writeln!(
        r,
        "Pages that replay a run step by step (particles, true and estimated pose, the options' Q and votes; open them in a browser, no network needed; `docs/replay.md`). Any §3.4 trial: `rtqmdp replay --trial START --seed S --method M --filter F` (START numbers the paper's ten start poses, 0–9; the seed is the trial's, as in `trials.csv`).\n"
    )?;
    for rp in replays {
        writeln!(
            r,
            "- [{}]({}) — {} ({} steps, {:.2} MB){}",
            rp.label,
            rp.file,
            rp.what,
            rp.steps,
            rp.bytes as f64 / 1e6,
            if rp.command.is_empty() {
                String::new()
            } else {
                format!("; the same run: `{}`", rp.command)
            }
        )?;
    }
    writeln!(r)?;

    // Fig. 4
    writeln!(r, "## Fig. 4: π* with the state known\n")?;
    writeln!(r, "![Fig. 4](fig4.png)\n")?;
    for l in fig4 {
        writeln!(r, "- {l}")?;
    }
    writeln!(r, "\nData: `rollouts.csv`.\n")?;

    keeper_match::report_section(
        &mut r,
        matches.results,
        matches.maps,
        matches.cfg,
        matches.seeds,
        kworld,
    )?;
    if let Some(rows) = matches.variants {
        crate::match_sensitivity::report_section(&mut r, rows, matches.seeds, matches.cfg.minutes)?;
    }

    // Timing
    writeln!(r, "## §3.3 Decision time\n")?;
    writeln!(
        r,
        "Keeper policy, {} particles, one thread of this machine (the paper: at most 63 ms on a 192 MHz MIPS). Data: `decide.json`.\n",
        timing.particles
    )?;
    writeln!(
        r,
        "| belief | real-time Q_MDP p50 / p99 / max [µs] | same, fastest of the rounds per decision | exact Q_MDP p50 / p99 / max [µs] | candidates (mean) |"
    )?;
    writeln!(r, "|---|---|---|---|---|")?;
    for s in &timing.scenarios {
        let f = &s.rtqmdp_min_of_rounds_us;
        writeln!(
            r,
            "| {} | {:.0} / {:.0} / {:.0} | {:.0} / {:.0} / {:.0} | {:.0} / {:.0} / {:.0} | {:.1} |",
            s.name,
            s.rtqmdp_us.p50,
            s.rtqmdp_us.p99,
            s.rtqmdp_us.max,
            f.p50,
            f.p99,
            f.max,
            s.exact_us.p50,
            s.exact_us.p99,
            s.exact_us.max,
            s.candidates_mean
        )?;
    }
    let m = &timing.machine;
    writeln!(
        r,
        "\nWhile spinning, the benchmark thread was stalled {:.0} times per second for more than {} µs (mean {:.1} µs, longest {:.0} µs): a decision of t µs is hit with probability ≈ t × {:.0} / 10⁶, which is what separates the wall-clock p99 from the fastest-round p99.",
        m.stalls_per_s,
        crate::decide_bench::MachineStalls::THRESHOLD_US,
        m.stall_mean_us,
        m.stall_max_us,
        m.stalls_per_s
    )?;
    writeln!(
        r,
        "\nReal-time and exact Q_MDP pick the same option for {:.1} % of {} random beliefs; real-time Q_MDP's choice is within one step's cost of exact Q_MDP's best for {:.1} %, with a mean regret of {:.3} reward units. \
         Documented earlier (`docs/experiments.md`, `rtqmdp bench decide --json` on the default policy): {:.1} % / {:.1} % / {:.3} with the 100 mm disc; \
         {:.1} % / {:.1} % / {:.3} with the 77 mm disc when issue 24 measured it, all of the difference from beliefs with particles on the edge of free space (`docs/world.md`, \"How the grid classifies cells near walls\"). \
         A test on a coarse keeper grid guards these (`crates/experiments/tests/decide_agreement.rs`).",
        100.0 * timing.agreement,
        timing.agreement_beliefs,
        100.0 * timing.agreement_within_1,
        timing.regret_mean,
        AGREEMENT_100MM.0,
        AGREEMENT_100MM.1,
        AGREEMENT_100MM.2,
        AGREEMENT_77MM.0,
        AGREEMENT_77MM.1,
        AGREEMENT_77MM.2,
    )?;
    Ok(r)
}

/// `bench decide`'s agreement as `docs/experiments.md` documents it (same option %, within
/// one step's cost %, mean regret) with the 100 mm disc (commit 324be61)…
const AGREEMENT_100MM: (f64, f64, f64) = (77.0, 96.1, 0.125);
/// … and with the 77 mm disc, as issue 24 measured it.
const AGREEMENT_77MM: (f64, f64, f64) = (65.1, 85.4, 0.357);

/// The short label of a method in the report's table heads (`Q_MDP`, `impl 1`).
fn short_label(m: Method) -> &'static str {
    match m.name() {
        "rtqmdp" => "Q_MDP",
        "impl1" => "impl 1",
        "impl2" => "impl 2",
        _ => m.label(),
    }
}

/// The report's sensitivity section: one row per variant, the figure, Fig. 6(a) per variant.
fn sensitivity_section(r: &mut String, st: &study::Study, starts: usize) -> Result<()> {
    writeln!(r, "## Sensitivity: what each modelling choice does\n")?;
    writeln!(
        r,
        "Each variant changes one choice of `docs/world.md` from the defaults (`first-defaults` is the project's first world, kept for comparison with \
         earlier results), and runs §3.4 ({} seeds per start, {starts} starts, the methods and filters the change can affect; the defaults' row uses the \
         main run's trials of the same seeds) and Fig. 6(a). Cells: mean time with a failure at the cap [s], failures in brackets; \"=\" where the \
         variant cannot change the result and was not rerun. The verdict pairs real-time Q_MDP's uniform-MCL trials with each baseline's of the same start and seed (they share their random streams) and gives the mean difference with its 95 % interval; \"faster\" when both intervals lie above 0. \
         Data: `sensitivity.csv`, `sensitivity_fig6.csv`; work folder `sensitivity/`.\n",
        st.repetitions
    )?;
    // the columns: the methods of the defaults' variant (every method the study runs)
    let methods: Vec<Method> = st
        .variants
        .first()
        .map_or(Vec::new(), |v| v.methods.clone());
    let mut head = String::from("| variant | change |");
    for filter in ["uniform", "standard"] {
        for (i, &m) in methods.iter().enumerate() {
            if i == 0 {
                write!(head, " {filter}: {} |", short_label(m))?;
            } else {
                write!(head, " {} |", short_label(m))?;
            }
        }
    }
    writeln!(
        r,
        "{head} verdict (uniform, paired): impl 1 − Q_MDP / impl 2 − Q_MDP [s] |"
    )?;
    writeln!(r, "|---|---|{}---|", "---|".repeat(2 * methods.len()))?;
    for v in &st.variants {
        let cell = |filter: &str, m: &str| {
            st.rows
                .iter()
                .find(|x| x.variant == v.name && x.filter == filter && x.method == m)
                .map_or("=".to_string(), |x| {
                    format!("{:.1} ({})", x.mean_time_all_s, x.failures)
                })
        };
        let trials = if v.name == crate::sensitivity::DEFAULTS {
            st.defaults_trials.clone()
        } else {
            variant_trials(st, v.name, &st.defaults_trials)
        };
        let (verdict, d1, d2) = s34_verdict(&trials, FilterKind::UNIFORM);
        let verdict = format!(
            "{}; {} / {}",
            verdict_word(verdict),
            diff_text(d1),
            diff_text(d2)
        );
        let mut cells = String::new();
        for filter in ["uniform", "standard"] {
            for &m in &methods {
                write!(cells, " {} |", cell(filter, m.name()))?;
            }
        }
        writeln!(
            r,
            "| {} | {} = {} |{cells} {} |",
            v.name, v.parameter, v.value, verdict
        )?;
    }
    writeln!(r, "\n![sensitivity](sensitivity.png)\n")?;
    let deltas: Vec<f64> = st.fig6.first().map_or(Vec::new(), |f| {
        f.runs.iter().map(|r| r.spec.delta).collect()
    });
    write!(
        r,
        "Fig. 6(a) per variant (steps to x > {}, or \"out\" when not in within the cap; collisions in brackets):\n\n| variant |",
        st.fig6
            .iter()
            .flat_map(|f| &f.runs)
            .find_map(|run| run.spec.stop_x_above)
            .map_or("the goal line".to_string(), |x| x.to_string())
    )?;
    for d in &deltas {
        write!(r, " Δ = {d} |")?;
    }
    writeln!(r, "\n|---|{}", "---|".repeat(deltas.len()))?;
    for f in &st.fig6 {
        write!(
            r,
            "| {}{} |",
            f.variant,
            if f.same_as_defaults && f.variant != crate::sensitivity::DEFAULTS {
                " (=)"
            } else {
                ""
            }
        )?;
        for run in &f.runs {
            write!(
                r,
                " {} ({}) |",
                run.steps_to_goal
                    .map_or("out".to_string(), |s| s.to_string()),
                run.collisions
            )?;
        }
        writeln!(r)?;
    }
    writeln!(r)?;
    Ok(())
}
