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
/// and the default filter named in `world.filter.kind` must be a registered filter of the
/// keeper field (`rtqmdp_filter::FilterKind::for_world(false)`; the lidar kinds need a map).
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
    match rtqmdp_filter::FilterKind::named(&world.filter.kind) {
        Ok(k) if !k.on_map() => Ok(checked),
        Ok(k) => Err(invalid(
            "world.filter.kind",
            format!("a registered filter of the keeper field ({})", known()),
            format!("{:?} (a filter for maps)", k.name()),
        )),
        Err(e) => Err(invalid(
            "world.filter.kind",
            format!("a registered filter of the keeper field ({})", known()),
            format!("{:?}", e.name),
        )),
    }
}
