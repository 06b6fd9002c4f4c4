/// Errors building a task from its configuration.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// A configuration field is invalid.
    #[error("{field}: expected {expected}, got {got}")]
    Invalid {
        /// Dotted path of the field, e.g. `finals.secure_ball.max_r`.
        field: String,
        /// What was expected.
        expected: String,
        /// What was found.
        got: String,
    },
    /// The configuration text could not be parsed.
    #[error("{source_name}: {message}")]
    Parse {
        /// The file or source name.
        source_name: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// The embedded world configuration is invalid.
    #[error("world.{0}")]
    World(#[from] rtqmdp_world::WorldError),
    /// A grid could not be built.
    #[error("grid: {0}")]
    Grid(#[from] rtqmdp_grid::GridError),
    /// The model is invalid for the solver.
    #[error(transparent)]
    Mdp(#[from] rtqmdp_mdp::MdpError),
}

pub(crate) fn invalid(
    field: impl Into<String>,
    expected: impl Into<String>,
    got: impl std::fmt::Display,
) -> TaskError {
    let got = got.to_string();
    // a number as a user would write it: 1e300 displays as 301 digits
    let got = match got.parse::<f64>() {
        Ok(x) if got.len() > 20 => format!("{x:e}"),
        _ => got,
    };
    TaskError::Invalid {
        field: field.into(),
        expected: expected.into(),
        got,
    }
}

/// The world section as a task checks it: [`WorldConfig::check`](rtqmdp_world::WorldConfig::check),
/// and its filter section (`world.filter`, the filter crate's
/// [`FilterSettings`](rtqmdp_filter::FilterSettings)) must read and check, its default `kind`
/// being a registered filter of the keeper field (`rtqmdp_filter::FilterKind::for_world(false)`;
/// the lidar kinds need a map). Errors name `world.filter.KEY`.
pub(crate) fn check_world(
    world: &rtqmdp_world::WorldConfig,
) -> Result<rtqmdp_world::World, TaskError> {
    let checked = world.check()?;
    let known = || {
        rtqmdp_filter::FilterKind::for_world(false)
            .map(|k| k.name())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let settings = rtqmdp_filter::FilterSettings::of_config(world).map_err(|e| match e {
        rtqmdp_filter::FilterError::Section { message } => invalid(
            "world.filter",
            "the filter's keys (docs/world.md, \"Filter parameters\")",
            message,
        ),
        other => invalid("world.filter", "a filter section", other),
    })?;
    match rtqmdp_filter::FilterKind::named(&settings.kind) {
        Ok(k) if !k.on_map() => {}
        Ok(k) => {
            return Err(invalid(
                "world.filter.kind",
                format!("a registered filter of the keeper field ({})", known()),
                format!("{:?} (a filter for maps)", k.name()),
            ));
        }
        Err(e) => {
            return Err(invalid(
                "world.filter.kind",
                format!("a registered filter of the keeper field ({})", known()),
                format!("{:?}", e.name),
            ));
        }
    }
    settings.check().map_err(|e| match e {
        rtqmdp_filter::FilterError::Invalid {
            path,
            expected,
            found,
        } => invalid(format!("world.{path}"), expected, found),
        other => invalid("world.filter", "a filter section", other),
    })?;
    Ok(checked)
}
