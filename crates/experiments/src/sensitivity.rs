//! The sensitivity study: the §3.4 comparison and Fig. 6(a) under one changed modelling choice
//! at a time. Every choice is argued in the project's `docs/world.md`; a variant changes one
//! setting of the world from the defaults (the caller's base configuration), except
//! `first-defaults`, the project's first world (100 mm disc, 80 mm / 8° jitter), kept to
//! compare with the results measured before the defaults were argued.

use crate::return_trials::{Method, TrialResult};
use crate::stats::summarize;
use rtqmdp_decide::StandStillRule;
use rtqmdp_filter::{FilterKind, FilterSettings};
use rtqmdp_world::{CollisionModel, WorldConfig};
use serde::Serialize;

/// One variant of the study.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Short name (`sensitivity.csv`'s `variant`), e.g. `radius-50`.
    pub name: &'static str,
    /// The configuration key that differs from the defaults, e.g. `field.robot_radius`.
    pub parameter: &'static str,
    /// Its value in this variant, as text.
    pub value: String,
    /// The world of this variant (the base with the change applied).
    pub world: WorldConfig,
    /// Whether real-time Q_MDP may stand still in the §3.4 trials.
    pub stand_still: StandStillRule,
    /// The methods whose trials can differ from the defaults' (the others are not rerun).
    pub methods: Vec<Method>,
    /// The filters whose trials can differ from the defaults'.
    pub filters: Vec<FilterKind>,
    /// Whether the MDPs (footprint, actions) differ, so both tasks must be solved anew.
    pub changes_mdp: bool,
    /// Whether Fig. 6(a) can differ (it uses neither the filter nor the camera: only the
    /// keeper's MDP and the simulator's collisions matter).
    pub changes_fig6: bool,
}

/// The name of the defaults' row.
pub const DEFAULTS: &str = "defaults";

/// `base` with its filter section `settings` changed by `edit`.
fn with_filter(
    base: &WorldConfig,
    settings: &FilterSettings,
    edit: impl FnOnce(&mut FilterSettings),
) -> WorldConfig {
    let mut s = settings.clone();
    edit(&mut s);
    let mut w = base.clone();
    s.store(&mut w);
    w
}

/// The variants, each changing one choice of `docs/world.md` from `base`; the first is the
/// base itself ([`DEFAULTS`]).
///
/// # Errors
/// The filter's refusal of `base`'s filter section.
pub fn variants(base: &WorldConfig) -> Result<Vec<Variant>, rtqmdp_filter::FilterError> {
    let settings = FilterSettings::of_config(base)?;
    let all = vec![FilterKind::UNIFORM, FilterKind::STANDARD];
    let v = |name, parameter, value: String, world: WorldConfig| Variant {
        name,
        parameter,
        value,
        world,
        stand_still: StandStillRule::Never,
        methods: Method::PAPER.to_vec(),
        filters: all.clone(),
        changes_mdp: false,
        changes_fig6: false,
    };
    let mut out = vec![v(DEFAULTS, "-", "-".into(), base.clone())];

    for r in [50.0, 100.0] {
        let mut w = base.clone();
        w.field.robot_radius = r;
        if r != base.field.robot_radius {
            out.push(Variant {
                changes_mdp: true,
                changes_fig6: true,
                ..v(
                    if r == 50.0 { "radius-50" } else { "radius-100" },
                    "field.robot_radius",
                    format!("{r}"),
                    w,
                )
            });
        }
    }
    for (name, xy, theta) in [
        ("jitter-80mm-8deg", 80.0, 8.0),
        ("jitter-40mm-4deg", 40.0, 4.0),
    ] {
        let w = with_filter(base, &settings, |f| {
            f.uniform_jitter.xy = xy;
            f.uniform_jitter.theta = theta;
            f.uniform_jitter.duplicates_only = true;
        });
        out.push(Variant {
            filters: vec![FilterKind::UNIFORM],
            ..v(
                name,
                "filter.uniform_jitter",
                format!("{xy} mm / {theta} deg on duplicates"),
                w,
            )
        });
    }
    // expansion resetting (emcl's radii, `docs/world.md`): off, halved, doubled
    for (name, f) in [
        ("expansion-off", 0.0),
        ("expansion-half", 0.5),
        ("expansion-double", 2.0),
    ] {
        let e = &settings.uniform_expansion;
        let (xy, theta) = (e.xy * f, e.theta * f);
        let w = with_filter(base, &settings, |s| {
            s.uniform_expansion.xy = xy;
            s.uniform_expansion.theta = theta;
        });
        let value = format!("{xy} mm / {theta} deg");
        out.push(Variant {
            filters: vec![FilterKind::UNIFORM],
            ..v(name, "filter.uniform_expansion", value, w)
        });
    }
    {
        let w = with_filter(base, &settings, |f| {
            f.uniform_jitter.spread_factor = 0.36;
            f.uniform_jitter.duplicates_only = true;
        });
        out.push(Variant {
            filters: vec![FilterKind::UNIFORM],
            ..v(
                "jitter-spread-0.36",
                "filter.uniform_jitter.spread_factor",
                "0.36 x the cloud's std".into(),
                w,
            )
        });
    }
    {
        let mut w = base.clone();
        w.camera.pan_amplitude = 89.6;
        out.push(v("pan-89.6deg", "camera.pan_amplitude", "89.6".into(), w));
    }
    {
        let w = with_filter(base, &settings, |f| f.gate_sigmas = 2.0);
        out.push(v("gate-2sigma", "filter.gate_sigmas", "2".into(), w));
    }
    {
        let mut w = base.clone();
        w.camera.distance_sigma_ratio = 0.10;
        out.push(v(
            "distance-sigma-10pct",
            "camera.distance_sigma_ratio",
            "0.10".into(),
            w,
        ));
    }
    {
        let mut w = base.clone();
        w.collision = CollisionModel::Slide;
        out.push(Variant {
            changes_fig6: true,
            ..v("collision-slide", "collision", "slide".into(), w)
        });
    }
    {
        let mut w = base.clone();
        for a in &mut w.actions {
            if a.dx < 0.0 {
                a.dx *= 0.6;
            }
            a.dy *= 0.6;
        }
        out.push(Variant {
            changes_mdp: true,
            changes_fig6: true,
            ..v(
                "slow-back-side",
                "actions",
                "backward and sideways steps x 0.6".into(),
                w,
            )
        });
    }
    out.push(Variant {
        stand_still: StandStillRule::Voted,
        methods: vec![Method::RTQMDP],
        ..v(
            "stand-still-voted",
            "rtqmdp stand still (§3.4)",
            "voted".into(),
            base.clone(),
        )
    });
    {
        let mut w = with_filter(base, &settings, |f| {
            f.uniform_jitter.xy = 80.0;
            f.uniform_jitter.theta = 8.0;
            f.uniform_jitter.duplicates_only = true;
        });
        w.field.robot_radius = 100.0;
        out.push(Variant {
            changes_mdp: true,
            changes_fig6: true,
            ..v(
                "first-defaults",
                "field.robot_radius + filter.uniform_jitter",
                "100 mm; 80 mm / 8 deg".into(),
                w,
            )
        });
    }
    Ok(out)
}

/// One row of `sensitivity.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensitivityRow {
    /// Variant name.
    pub variant: String,
    /// The changed configuration key.
    pub parameter: String,
    /// Its value.
    pub value: String,
    /// Method.
    pub method: &'static str,
    /// Filter.
    pub filter: &'static str,
    /// Trials.
    pub trials: usize,
    /// Trials not in the goal at the cap.
    pub failures: usize,
    /// Mean time with a failure counted at the cap \[s\].
    pub mean_time_all_s: f64,
    /// Mean time of the trials that reached the goal \[s\] (NaN if none).
    pub mean_time_reached_s: f64,
    /// 95 % interval of `mean_time_all_s` (Student t) \[s\].
    pub ci95_low_s: f64,
    /// Upper end.
    pub ci95_high_s: f64,
    /// Wall collisions per trial.
    pub collisions_per_trial: f64,
}

/// The rows of one variant: one per (method, filter) present in `results`, in the paper's
/// method order, uniform MCL first.
pub fn rows(variant: &Variant, results: &[TrialResult]) -> Vec<SensitivityRow> {
    let mut out = Vec::new();
    for filter in [FilterKind::UNIFORM, FilterKind::STANDARD] {
        for m in crate::return_trials::methods_of(results) {
            let r: Vec<&TrialResult> = results
                .iter()
                .filter(|t| t.spec.method == m && t.spec.filter == filter)
                .collect();
            if r.is_empty() {
                continue;
            }
            let all: Vec<f64> = r.iter().map(|t| t.time_s).collect();
            let reached: Vec<f64> = r.iter().filter(|t| t.reached).map(|t| t.time_s).collect();
            let s = summarize(&all).expect("non-empty");
            out.push(SensitivityRow {
                variant: variant.name.into(),
                parameter: variant.parameter.into(),
                value: variant.value.clone(),
                method: m.as_str(),
                filter: crate::return_trials::filter_name(filter),
                trials: r.len(),
                failures: r.len() - reached.len(),
                mean_time_all_s: s.mean,
                mean_time_reached_s: summarize(&reached).map_or(f64::NAN, |x| x.mean),
                ci95_low_s: s.ci95_lo,
                ci95_high_s: s.ci95_hi,
                collisions_per_trial: r.iter().map(|t| t.collisions as f64).sum::<f64>()
                    / r.len() as f64,
            });
        }
    }
    out
}

use crate::table::two_decimals_or_empty as num;

/// `sensitivity.csv`: `variant, parameter, value, method, filter, trials, failures,
/// mean_time_all_s, mean_time_reached_s, ci95_low_s, ci95_high_s, collisions_per_trial`
/// (an empty field for a mean that does not exist).
pub fn to_csv(rows: &[SensitivityRow]) -> String {
    let mut t = crate::table::CsvText::new(&[
        "variant",
        "parameter",
        "value",
        "method",
        "filter",
        "trials",
        "failures",
        "mean_time_all_s",
        "mean_time_reached_s",
        "ci95_low_s",
        "ci95_high_s",
        "collisions_per_trial",
    ]);
    for r in rows {
        t.row([
            r.variant.to_string(),
            r.parameter.to_string(),
            r.value.to_string(),
            r.method.to_string(),
            r.filter.to_string(),
            r.trials.to_string(),
            r.failures.to_string(),
            num(r.mean_time_all_s),
            num(r.mean_time_reached_s),
            num(r.ci95_low_s),
            num(r.ci95_high_s),
            num(r.collisions_per_trial),
        ]);
    }
    t.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_changes_exactly_what_it_says() {
        let base = WorldConfig::default();
        let vs = variants(&base).unwrap();
        assert_eq!(vs[0].name, DEFAULTS);
        assert_eq!(vs[0].world, base);
        let mut names = std::collections::BTreeSet::new();
        for v in &vs {
            assert!(names.insert(v.name), "duplicate variant {}", v.name);
            assert!(v.world.check().is_ok(), "{} is a valid world", v.name);
            if v.name == DEFAULTS || v.name == "stand-still-voted" {
                assert_eq!(v.world, base);
                continue;
            }
            assert_ne!(v.world, base, "{} changes the world", v.name);
            // a variant that keeps the MDP's parts keeps the footprint and the actions
            if !v.changes_mdp {
                assert_eq!(v.world.field, base.field, "{}", v.name);
                assert_eq!(v.world.actions, base.actions, "{}", v.name);
            }
        }
    }

    #[test]
    fn csv_has_the_documented_columns_and_quotes_commas() {
        let v = &variants(&WorldConfig::default()).unwrap()[0];
        let r = SensitivityRow {
            variant: v.name.into(),
            parameter: "a, b".into(),
            value: "-".into(),
            method: "rtqmdp",
            filter: "uniform",
            trials: 2,
            failures: 1,
            mean_time_all_s: 100.0,
            mean_time_reached_s: 20.0,
            ci95_low_s: f64::NAN,
            ci95_high_s: f64::NAN,
            collisions_per_trial: 0.5,
        };
        let csv = to_csv(&[r]);
        let mut lines = csv.lines();
        assert_eq!(lines.next().unwrap().split(',').count(), 12);
        assert_eq!(
            lines.next().unwrap(),
            "defaults,\"a, b\",-,rtqmdp,uniform,2,1,100.00,20.00,,,0.50"
        );
    }
}
