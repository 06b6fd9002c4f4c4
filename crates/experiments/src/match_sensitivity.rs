//! What the match's unsourced defaults do: the matches of [`keeper_match`](crate::keeper_match)
//! rerun with one `[world.play]` value changed at a time (the defaults are argued in
//! `docs/world.md`, "The match"; most of them have no source, so their effect is published
//! here rather than assumed away).

use crate::ExperimentError;
use crate::keeper_match::{self, MatchConfig, MatchMethod, MatchResult, MethodSummary};
use crate::table::CsvText;
use rayon::prelude::*;
use rtqmdp_decide::Solved;
use rtqmdp_tasks::KeeperTask;
use rtqmdp_world::{PlayConfig, World};
use std::path::Path;

/// One variant: a name, the parameter it changes, the value, and the world with it.
#[derive(Debug, Clone)]
pub struct PlayVariant {
    /// Short name (`defaults` for none).
    pub name: String,
    /// The parameter's path in the configuration (`world.play.…`).
    pub parameter: &'static str,
    /// The value, as text.
    pub value: String,
    /// The world with the change, checked.
    pub world: World,
}

/// The methods a variant is played with: the method under test, the oracle and no keeper
/// (the mean-pose baselines are in the main table).
pub const VARIANT_METHODS: [MatchMethod; 3] = [
    MatchMethod::RTQMDP,
    MatchMethod::Oracle,
    MatchMethod::NoKeeper,
];

/// The defaults and one variant per unsourced (or loosely sourced) value of `[world.play]`,
/// each a change in both directions where that makes sense.
///
/// # Errors
/// A variant the world check refuses (it would name the field).
pub fn variants(world: &World) -> Result<Vec<PlayVariant>, ExperimentError> {
    type Edit = fn(&mut PlayConfig);
    let edits: [(&str, &'static str, &str, Edit); 12] = [
        ("decel_250", "play.ball_deceleration", "250", |p| {
            p.ball_deceleration = 250.0
        }),
        ("decel_450", "play.ball_deceleration", "450", |p| {
            p.ball_deceleration = 450.0
        }),
        ("wall_e_0.3", "play.wall_restitution", "0.3", |p| {
            p.wall_restitution = 0.3
        }),
        ("wall_e_0.7", "play.wall_restitution", "0.7", |p| {
            p.wall_restitution = 0.7
        }),
        ("keeper_e_0.1", "play.keeper_restitution", "0.1", |p| {
            p.keeper_restitution = 0.1
        }),
        ("keeper_e_0.6", "play.keeper_restitution", "0.6", |p| {
            p.keeper_restitution = 0.6
        }),
        ("shot_900", "play.attacker.shot_speed_mean", "900", |p| {
            p.attacker.shot_speed_mean = 900.0
        }),
        ("shot_1600", "play.attacker.shot_speed_mean", "1600", |p| {
            p.attacker.shot_speed_mean = 1600.0
        }),
        ("aim_10deg", "play.attacker.aim_sigma", "10", |p| {
            p.attacker.aim_sigma = 10.0
        }),
        (
            "timeout_0.75s",
            "play.ball_tracker.timeout_s",
            "0.75",
            |p| p.ball_tracker.timeout_s = 0.75,
        ),
        ("timeout_3s", "play.ball_tracker.timeout_s", "3", |p| {
            p.ball_tracker.timeout_s = 3.0
        }),
        (
            "head_pans",
            "play.ball_tracker.track_with_head",
            "false",
            |p| p.ball_tracker.track_with_head = false,
        ),
    ];
    let mut out = vec![PlayVariant {
        name: crate::sensitivity::DEFAULTS.to_string(),
        parameter: "",
        value: String::new(),
        world: world.clone(),
    }];
    for (name, parameter, value, edit) in edits {
        let mut c = world.config().clone();
        edit(&mut c.play);
        let w = c.check().map_err(|e| ExperimentError::Invalid {
            field: "match variant",
            expected: "a valid world",
            got: format!("{name}: {e}"),
        })?;
        out.push(PlayVariant {
            name: name.to_string(),
            parameter,
            value: value.to_string(),
            world: w,
        });
    }
    Ok(out)
}

/// The matches of one variant.
#[derive(Debug, Clone)]
pub struct VariantResult {
    /// The variant's name.
    pub name: String,
    /// Its parameter.
    pub parameter: &'static str,
    /// Its value.
    pub value: String,
    /// Per method, in [`VARIANT_METHODS`] order.
    pub summary: Vec<MethodSummary>,
}

/// Plays every variant with [`VARIANT_METHODS`] on `seeds`, in parallel on the current rayon
/// pool (deterministic per variant, method and seed).
///
/// # Errors
/// As [`keeper_match::run_match`].
pub fn run(
    solved: Solved<'_, KeeperTask>,
    variants: &[PlayVariant],
    seeds: &[u64],
    cfg: &MatchConfig,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<VariantResult>, ExperimentError> {
    let jobs: Vec<(usize, MatchMethod, u64)> = (0..variants.len())
        .flat_map(|v| {
            VARIANT_METHODS
                .iter()
                .flat_map(move |&m| seeds.iter().map(move |&s| (v, m, s)))
        })
        .collect();
    let results: Vec<(usize, MatchResult)> = jobs
        .par_iter()
        .map(|&(v, m, s)| {
            let r = keeper_match::run_match(solved, &variants[v].world, m, s, cfg);
            tick();
            r.map(|r| (v, r))
        })
        .collect::<Result<_, _>>()?;
    Ok(variants
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let rs: Vec<MatchResult> = results
                .iter()
                .filter(|(k, _)| *k == i)
                .map(|(_, r)| r.clone())
                .collect();
            VariantResult {
                name: v.name.clone(),
                parameter: v.parameter,
                value: v.value.clone(),
                summary: keeper_match::summarize(&rs),
            }
        })
        .collect())
}

/// `match_sensitivity.csv`: one row per variant and method.
pub fn to_csv(rows: &[VariantResult]) -> String {
    let mut t = CsvText::new(&[
        "variant",
        "parameter",
        "value",
        "method",
        "minutes",
        "shots",
        "goals",
        "goals_per_20",
        "ci95_low",
        "ci95_high",
        "goals_per_shot",
        "longest_shot_gap_s",
        "stalls",
    ]);
    for v in rows {
        for s in &v.summary {
            t.row([
                v.name.clone(),
                v.parameter.to_string(),
                v.value.clone(),
                s.method.as_str().to_string(),
                format!("{:.1}", s.minutes),
                s.shots.to_string(),
                s.goals.to_string(),
                format!("{:.2}", s.goals_per_20),
                format!("{:.2}", s.goals_per_20_lo),
                format!("{:.2}", s.goals_per_20_hi),
                format!("{:.3}", s.goals_per_shot),
                format!("{:.1}", s.longest_shot_gap_s),
                s.stalls.to_string(),
            ]);
        }
    }
    t.finish()
}

/// `match_sensitivity.png` / `.svg` in `dir`: goals per 20 minutes with intervals, one row
/// per variant, one series per method.
pub fn draw(rows: &[VariantResult], dir: &Path) -> Result<(), ExperimentError> {
    let names: Vec<&str> = rows.iter().map(|v| v.name.as_str()).collect();
    let series: Vec<&str> = VARIANT_METHODS.iter().map(|m| m.as_str()).collect();
    let mut chart = rtqmdp_plot::IntervalChart::new(
        "matches: goals per 20 min when one [world.play] value changes",
        "goals per 20 min (95 % interval)",
        &names,
        &series,
    );
    let mut points = Vec::new();
    for (c, v) in rows.iter().enumerate() {
        for s in &v.summary {
            if let Some(k) = VARIANT_METHODS.iter().position(|&m| m == s.method) {
                points.push(rtqmdp_plot::Interval {
                    category: c,
                    series: k,
                    value: s.goals_per_20,
                    low: s.goals_per_20_lo,
                    high: s.goals_per_20_hi,
                });
            }
        }
    }
    chart.panel("", points);
    chart.save_png(dir.join("match_sensitivity.png"))?;
    chart.save_svg(dir.join("match_sensitivity.svg"))?;
    Ok(())
}

/// The report's paragraph and table for the variants.
pub fn report_section(
    r: &mut String,
    rows: &[VariantResult],
    seeds: usize,
    minutes: f64,
) -> std::fmt::Result {
    use std::fmt::Write as _;
    writeln!(
        r,
        "### What the match's defaults do\n\nEach row changes one `[world.play]` value from the defaults and replays {seeds} × {minutes} min with real-time Q_MDP, the oracle and no keeper \
         (the same seeds as above). Most of these values have no source (`docs/world.md`, \"The match\"); this is how much the verdict leans on them.\n"
    )?;
    writeln!(
        r,
        "| variant | parameter = value | rtqmdp | oracle | no keeper | rtqmdp clearly fewer than no keeper |"
    )?;
    writeln!(r, "|---|---|---|---|---|---|")?;
    for v in rows {
        let get = |m| v.summary.iter().find(|s| s.method == m);
        let cell = |m| {
            get(m).map_or("–".to_string(), |s: &MethodSummary| {
                format!(
                    "{:.1} [{:.1}, {:.1}]",
                    s.goals_per_20, s.goals_per_20_lo, s.goals_per_20_hi
                )
            })
        };
        let clear = match (get(MatchMethod::RTQMDP), get(MatchMethod::NoKeeper)) {
            (Some(q), Some(n)) => {
                if keeper_match::clearly_fewer(q, n) {
                    "yes"
                } else {
                    "no"
                }
            }
            _ => "–",
        };
        let change = if v.parameter.is_empty() {
            "—".to_string()
        } else {
            format!(
                "`{}` = {}",
                v.parameter.trim_start_matches("play."),
                v.value
            )
        };
        writeln!(
            r,
            "| {} | {change} | {} | {} | {} | {clear} |",
            v.name,
            cell(MatchMethod::RTQMDP),
            cell(MatchMethod::Oracle),
            cell(MatchMethod::NoKeeper)
        )?;
    }
    writeln!(
        r,
        "\n![match sensitivity](match_sensitivity.png)\n\nData: `match_sensitivity.csv`.\n"
    )?;
    Ok(())
}
