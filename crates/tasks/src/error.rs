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
    TaskError::Invalid {
        field: field.into(),
        expected: expected.into(),
        got: got.to_string(),
    }
}

/// The world section as a task checks it: [`WorldConfig::check`](rtqmdp_world::WorldConfig::check),
/// and the default filter named in `world.filter.kind` must be registered
/// (`rtqmdp_filter::FilterKind::ALL`).
pub(crate) fn check_world(
    world: &rtqmdp_world::WorldConfig,
) -> Result<rtqmdp_world::World, TaskError> {
    let checked = world.check()?;
    rtqmdp_filter::FilterKind::named(&world.filter.kind).map_err(|e| {
        invalid(
            "world.filter.kind",
            format!("a registered filter ({})", e.known),
            format!("{:?}", e.name),
        )
    })?;
    Ok(checked)
}
