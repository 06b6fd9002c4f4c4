//! The mechanism behind the §3.4 and Fig. 6(a) outcomes: traced reruns of telling runs, the
//! cloud's width over time, and the option values of the decisions in front of the goal mouth.

use super::Result;
use crate::fig6::Fig6Spec;
use crate::mechanism::{self, TraceRow};
use crate::return_trials::{Method, TrialConfig, TrialResult, TrialSpec};
use rtqmdp_decide::Solved;
use rtqmdp_filter::FilterKind;
use rtqmdp_plot::LineChart;
use rtqmdp_policy::write_atomically;
use rtqmdp_tasks::{KeeperTask, ReturnTask};
use rtqmdp_world::World;
use std::fmt::Write as _;
use std::path::Path;

/// The traces and what was traced.
pub struct Mechanism {
    /// Every traced decision.
    pub rows: Vec<TraceRow>,
    /// The §3.4 cases traced: (world, start index, seed, why: `failure` or `slowest`).
    pub cases: Vec<(&'static str, usize, u64, &'static str)>,
    /// The methods each §3.4 case was rerun with.
    pub methods: Vec<Method>,
}

/// A world whose §3.4 trials are searched for telling cases.
pub struct Source<'a> {
    /// `defaults` or the variant's name.
    pub label: &'static str,
    /// Its return-to-goal policy.
    pub rsolved: Solved<'a, ReturnTask>,
    /// Its world.
    pub world: &'a World,
    /// Its trials.
    pub results: &'a [TrialResult],
}

/// Picks up to `n` §3.4 cases per source with uniform MCL — real-time Q_MDP's failures first,
/// then its slowest trials — and reruns each traced for every one of `methods` (same start
/// and seed); traces Fig. 6(a) at Δ ≥ 200 too.
#[allow(clippy::too_many_arguments)]
pub fn trace(
    sources: &[Source<'_>],
    trial: &TrialConfig,
    ksolved: Solved<'_, KeeperTask>,
    kworld: &World,
    fig6a: &[Fig6Spec],
    particles: usize,
    n: usize,
    methods: &[Method],
) -> Result<Mechanism> {
    let mut rows = Vec::new();
    let mut cases = Vec::new();
    for src in sources {
        let mut q: Vec<&TrialResult> = src
            .results
            .iter()
            .filter(|t| t.spec.method == Method::RTQMDP && t.spec.filter == FilterKind::UNIFORM)
            .collect();
        // failures first (in plan order), then the slowest
        q.sort_by(|a, b| {
            a.reached
                .cmp(&b.reached)
                .then(b.time_s.total_cmp(&a.time_s))
        });
        for t in q.iter().take(n) {
            cases.push((
                src.label,
                t.spec.start_index,
                t.spec.seed,
                if t.reached { "slowest" } else { "failure" },
            ));
            for &method in methods {
                let spec = TrialSpec {
                    method,
                    filter: FilterKind::UNIFORM,
                    ..t.spec
                };
                rows.extend(mechanism::trace_trial(
                    src.label,
                    src.rsolved,
                    src.world,
                    &spec,
                    trial,
                )?);
            }
        }
    }
    for spec in fig6a.iter().filter(|s| s.delta >= 200.0) {
        rows.extend(mechanism::trace_fig6(ksolved, kworld, spec, particles)?);
    }
    Ok(Mechanism {
        rows,
        cases,
        methods: methods.to_vec(),
    })
}

/// `mechanism.csv` and the figures: `mechanism_width_<world>.png` (the cloud's lateral spread
/// over time in the traced §3.4 runs of each world, per method) and `mechanism_fig6a.png` (what keeps the
/// Fig. 6(a) robot out: the value gap to the entering action and its wall risk).
pub fn write(m: &Mechanism, out: &Path) -> Result<()> {
    write_atomically(&out.join("mechanism.csv"), |w| {
        w.write_all(mechanism::to_csv(&m.rows).as_bytes())
    })?;
    let mut labels: Vec<&'static str> = m.cases.iter().map(|c| c.0).collect();
    labels.dedup();
    for label in labels {
        let mut width = LineChart::new(
            &format!(
                "§3.4 ({label}), uniform MCL: the cloud's std of y over time in the traced runs"
            ),
            "time [s]",
            "std y of the particles [mm]",
        );
        for (k, &(_, start, seed, _)) in m.cases.iter().filter(|c| c.0 == label).enumerate() {
            for (c, method) in m.methods.iter().map(|x| x.name()).enumerate() {
                let pts: Vec<(f64, f64)> = m
                    .rows
                    .iter()
                    .filter(|r| {
                        r.case == "s34"
                            && r.variant == label
                            && r.method == method
                            && r.start_index == start
                            && r.seed == seed
                    })
                    .map(|r| (r.t_s, r.std_y))
                    .collect();
                width.series(if k == 0 { method } else { "" }, pts, c);
            }
        }
        width.y_max(800.0);
        width.save_png(out.join(format!("mechanism_width_{label}.png")))?;
        width.save_svg(out.join(format!("mechanism_width_{label}.svg")))?;
    }

    let mut gap = LineChart::new(
        "Fig. 6(a): value of the chosen option minus that of π*(true state), and its wall cost",
        "step",
        "reward units",
    );
    for (c, delta) in [200.0, 250.0].iter().enumerate() {
        let rows: Vec<&TraceRow> = m
            .rows
            .iter()
            .filter(|r| r.case == "fig6a" && r.delta == *delta)
            .collect();
        let g: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.q_informed.is_finite())
            .map(|r| (r.step as f64, (r.q_chosen - r.q_informed).max(0.0)))
            .collect();
        let w: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.informed_wall_share.is_finite())
            .map(|r| (r.step as f64, 250.0 * r.informed_wall_share))
            .collect();
        gap.series(&format!("Δ = {delta}: Q(chosen) − Q(π*(true))"), g, 2 * c);
        gap.series(
            &format!("Δ = {delta}: 250 × share of particles a π*(true) step puts into a wall"),
            w,
            2 * c + 1,
        );
    }
    gap.save_png(out.join("mechanism_fig6a.png"))?;
    gap.save_svg(out.join("mechanism_fig6a.svg"))?;
    Ok(())
}

/// The decision of a traced run nearest to the goal mouth's centre (before entering).
fn nearest_the_mouth<'a>(
    rows: impl Iterator<Item = &'a TraceRow>,
    mouth_x: f64,
) -> Option<&'a TraceRow> {
    rows.filter(|r| r.x <= mouth_x).min_by(|a, b| {
        (a.x - mouth_x)
            .hypot(a.y)
            .total_cmp(&(b.x - mouth_x).hypot(b.y))
    })
}

/// Summary numbers of one traced run.
fn run_summary(rows: &[&TraceRow]) -> (usize, f64, f64) {
    let near: Vec<&&TraceRow> = rows
        .iter()
        .filter(|r| r.x > 1500.0 && r.y.abs() < 600.0)
        .collect();
    let mean = |f: &dyn Fn(&TraceRow) -> f64| {
        let v: Vec<f64> = near
            .iter()
            .map(|r| f(r))
            .filter(|x| x.is_finite())
            .collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    (
        near.len(),
        mean(&|r| r.std_y),
        mean(&|r| r.informed_wall_share),
    )
}

/// `n` in words for the report's prose (`three`), digits beyond ten.
fn count_word(n: usize) -> String {
    const WORDS: [&str; 11] = [
        "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    ];
    WORDS
        .get(n)
        .map_or_else(|| n.to_string(), |w| w.to_string())
}

/// The report's mechanism section.
pub fn report_section(r: &mut String, m: &Mechanism, world: &World) -> Result<()> {
    let mouth = world.field.own_goal_mouth().0;
    writeln!(r, "## The mechanism: what keeps a robot out of the goal\n")?;
    writeln!(
        r,
        "Traced reruns (`mechanism.csv`, every decision): the §3.4 cases below with uniform MCL, each run for all {} methods from the same \
         start and seed, and Fig. 6(a) at Δ = 200 and 250 mm. For each decision the trace holds the cloud's spread, the chosen option and its value, \
         the action π* takes at the *true* state (\"informed\": what a robot that knew its pose would do; in front of the goal, walk in), that action's \
         value in the decision and the share of the particles for which its nominal motion ends in a wall (each such particle costs −250).\n",
        count_word(m.methods.len())
    )?;
    let mut labels: Vec<&'static str> = m.cases.iter().map(|c| c.0).collect();
    labels.dedup();
    for label in &labels {
        writeln!(r, "![cloud width, {label}](mechanism_width_{label}.png)\n")?;
    }
    writeln!(
        r,
        "| case | method | decisions in front of the goal (x > 1500, \\|y\\| < 600) | mean std y there [mm] | mean share of the cloud that the informed step puts into a wall | nearest the mouth: true (x, y, θ) | chosen (Q) | informed (Q) | best options (Q, votes) |"
    )?;
    writeln!(r, "|---|---|---|---|---|---|---|---|---|")?;
    for &(variant, start, seed, why) in &m.cases {
        for method in m.methods.iter().map(|x| x.name()) {
            let rows: Vec<&TraceRow> = m
                .rows
                .iter()
                .filter(|x| {
                    x.case == "s34"
                        && x.variant == variant
                        && x.method == method
                        && x.start_index == start
                        && x.seed == seed
                })
                .collect();
            let (n, sy, share) = run_summary(&rows);
            let near = nearest_the_mouth(rows.iter().copied(), mouth);
            writeln!(
                r,
                "| {variant}: start {start}, seed {seed} (Q_MDP {why}) | {method} | {n} of {} | {:.0} | {:.2} | {} | {} | {} | {} |",
                rows.len(),
                sy,
                share,
                near.map_or("–".into(), |x| format!(
                    "({:.0}, {:.0}, {:.0})",
                    x.x, x.y, x.theta_deg
                )),
                near.map_or("–".into(), |x| format!(
                    "{} ({:.1})",
                    x.chosen, x.q_chosen
                )),
                near.map_or("–".into(), |x| format!(
                    "{} ({})",
                    x.informed,
                    if x.q_informed.is_finite() {
                        format!("{:.1}", x.q_informed)
                    } else {
                        "not a candidate".into()
                    }
                )),
                near.map_or("–".into(), |x| x.top_options.clone()),
            )?;
        }
    }
    writeln!(r)?;
    // One summary per world: how wide real-time Q_MDP's cloud stays in front of the goal, and
    // how far below the chosen option the informed step is valued there.
    for label in &labels {
        let q: Vec<&TraceRow> = m
            .rows
            .iter()
            .filter(|x| {
                x.case == "s34"
                    && x.variant == *label
                    && x.method == "rtqmdp"
                    && x.x > 1500.0
                    && x.y.abs() < 600.0
            })
            .collect();
        let mean = |v: Vec<f64>| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let std_y = mean(
            q.iter()
                .map(|x| x.std_y)
                .filter(|v| v.is_finite())
                .collect(),
        );
        let gap = mean(
            q.iter()
                .filter(|x| x.q_informed.is_finite() && x.q_chosen.is_finite())
                .map(|x| x.q_chosen - x.q_informed)
                .collect(),
        );
        // over the same decisions as the gap: those where the informed step was a candidate
        let wall = mean(
            q.iter()
                .filter(|x| x.q_informed.is_finite() && x.q_chosen.is_finite())
                .map(|x| x.informed_wall_share)
                .filter(|v| v.is_finite())
                .collect(),
        );
        let stood = q.iter().filter(|x| x.chosen == "stand").count();
        let fails = m
            .cases
            .iter()
            .filter(|c| c.0 == *label && c.3 == "failure")
            .count();
        writeln!(
            r,
            "- **{label}**: {} traced case(s), {fails} of them failures. In front of the goal real-time Q_MDP's cloud has a mean std y of {std_y:.0} mm \
             (the free part of the mouth is ±{:.0} mm for the robot's centre); where the informed step was a candidate it was valued {gap:.1} below the \
             chosen option on average, and there its nominal step would put {:.0} % of the cloud into a wall ({:.1} reward units at −250 each){}. {stood} of \
             its {} decisions there stood still{}.",
            m.cases.iter().filter(|c| c.0 == *label).count(),
            world.field.goal_half_width() - world.field.robot_radius(),
            100.0 * wall,
            250.0 * wall,
            if (250.0 * wall - gap).abs() <= 0.25 * gap.abs() {
                ": about the size of the gap"
            } else if 250.0 * wall > gap {
                ": more than the gap (the informed step also gains by entering)"
            } else {
                "; the rest of the gap is not explained by the nominal step's wall risk (candidates: the noisy successors, and successor cells \
                 near the posts that are out of the domain at their centres)"
            },
            q.len(),
            if stood > 0 {
                " (no walking action had a vote: every particle final or out of the domain; standing gives no motion noise to spread the cloud)"
            } else {
                ""
            }
        )?;
    }
    writeln!(r)?;
    writeln!(r, "![Fig. 6(a) gap](mechanism_fig6a.png)\n")?;
    for delta in [200.0, 250.0] {
        let rows: Vec<&TraceRow> = m
            .rows
            .iter()
            .filter(|x| x.case == "fig6a" && x.delta == delta)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let near = nearest_the_mouth(rows.iter().copied(), mouth);
        let share: Vec<f64> = rows
            .iter()
            .map(|x| x.informed_wall_share)
            .filter(|x| x.is_finite())
            .collect();
        writeln!(
            r,
            "- Fig. 6(a), Δ = {delta} mm: {} decisions; the informed step would put on average {:.0} % of the cloud into a wall ({:.0} reward units at −250 each). \
             Nearest the mouth at step {}: true ({:.0}, {:.0}, {:.0}), chose {} (Q {:.1}), informed {} (Q {}); best options {}.",
            rows.len(),
            100.0 * share.iter().sum::<f64>() / share.len().max(1) as f64,
            250.0 * share.iter().sum::<f64>() / share.len().max(1) as f64,
            near.map_or(0, |x| x.step),
            near.map_or(f64::NAN, |x| x.x),
            near.map_or(f64::NAN, |x| x.y),
            near.map_or(f64::NAN, |x| x.theta_deg),
            near.map_or("–", |x| x.chosen.as_str()),
            near.map_or(f64::NAN, |x| x.q_chosen),
            near.map_or("–", |x| x.informed.as_str()),
            near.map_or("–".into(), |x| if x.q_informed.is_finite() {
                format!("{:.1}", x.q_informed)
            } else {
                "not a candidate".into()
            }),
            near.map_or("–", |x| x.top_options.as_str()),
        )?;
    }
    writeln!(r)?;
    Ok(())
}
