//! `rtqmdp decide --policy DIR`: the JSON-lines decision server on standard input and output
//! (`rtqmdp_serve::server`), or over TCP with `--listen ADDR` (`rtqmdp_serve::listen`, its
//! limits from the flags); the protocol is described in `rtqmdp_serve::request`.

use anyhow::{Context, Result};
use rtqmdp_serve::listen::Event;
use rtqmdp_serve::{DecisionPolicy, ListenLimits, OpenOptions};
use std::io::{BufReader, BufWriter};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

/// `rtqmdp decide`.
#[derive(Debug, clap::Args)]
pub struct DecideArgs {
    /// A solve folder (`rtqmdp solve keeper|return --out DIR`), verified before use.
    #[arg(long)]
    pub policy: PathBuf,
    /// Serve newline-delimited JSON over TCP on this address (e.g. 127.0.0.1:7878) instead of
    /// standard input and output: a fixed pool of workers, each with its own decision maker
    /// made at start, within the limits below.
    #[arg(long)]
    pub listen: Option<String>,
    /// With --listen: connections served at once (a worker thread each, made at start); one
    /// more gets `{"error": "server: busy: …"}` and is closed.
    #[arg(long, default_value_t = ListenLimits::default().max_connections)]
    pub max_connections: usize,
    /// With --listen: the longest request line [MiB] (standard input: 64).
    #[arg(long, default_value_t = ListenLimits::default().max_line_bytes >> 20)]
    pub max_line_mib: usize,
    /// With --listen: request bytes held at once by all connections together [MiB] (the
    /// first 64 KiB of each line not counted); a line that does not fit gets
    /// `{"error": "server: busy: …"}`. A request's memory is up to about 23 times its line.
    #[arg(long, default_value_t = ListenLimits::default().in_flight_bytes >> 20)]
    pub in_flight_mib: usize,
    /// With --listen: close a connection from which no byte arrives for this long [s].
    #[arg(long, default_value_t = ListenLimits::default().idle_timeout.as_secs_f64())]
    pub idle_timeout: f64,
    /// With --listen: close a connection that does not take a reply within this long [s].
    #[arg(long, default_value_t = ListenLimits::default().write_timeout.as_secs_f64())]
    pub write_timeout: f64,
    /// Seed of the random successor draws: request k (counting from 0 per connection) is
    /// decision k of this seed.
    #[arg(long, default_value_t = rtqmdp_serve::DEFAULT_SEED)]
    pub seed: u64,
    /// The decision method, a name of the registry (rtqmdp, exact, impl1, impl2).
    #[arg(long, default_value = "rtqmdp", value_parser = rtqmdp_decide::Method::named)]
    pub method: rtqmdp_decide::Method,
    /// The task's configuration (TOML), when the folder does not record the one it was solved
    /// with (folders solved before this option existed with a non-default configuration).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Opens the policy as the arguments say.
fn open(args: &DecideArgs) -> Result<DecisionPolicy> {
    let config_toml = rtqmdp_serve::edge::read_config(args.config.as_deref())?;
    let t0 = Instant::now();
    let policy = DecisionPolicy::open_with(
        &args.policy,
        &OpenOptions {
            config_toml,
            seed: args.seed,
            method: args.method,
        },
    )?;
    let m = policy.manifest();
    eprintln!(
        "opened {} ({} task, configuration {}) in {:.1} ms; method {}, seed {}",
        args.policy.display(),
        policy.task(),
        m.config_hash,
        t0.elapsed().as_secs_f64() * 1e3,
        policy.method(),
        args.seed
    );
    if let Some(note) = m.unconverged_note() {
        eprintln!("{note}");
    }
    for w in policy.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(policy)
}

/// The limits of `--listen` from the flags, checked before the policy is opened.
fn limits(args: &DecideArgs) -> Result<ListenLimits> {
    let limits = ListenLimits::in_units(
        args.max_connections,
        args.max_line_mib,
        args.in_flight_mib,
        args.idle_timeout,
        args.write_timeout,
    );
    limits.map_err(|e| match e {
        rtqmdp_serve::ServeError::Limits { field, what } => {
            anyhow::anyhow!("--{}: {what}", field.replace('_', "-"))
        }
        e => e.into(),
    })
}

/// Runs the server until standard input ends (or forever with `--listen`).
pub fn run(args: DecideArgs) -> Result<ExitCode> {
    let limits = args.listen.as_ref().map(|_| limits(&args)).transpose()?;
    let mut policy = open(&args)?;
    let (Some(addr), Some(limits)) = (&args.listen, limits) else {
        // a large buffer: a request of 1000 particles is about 60 kB
        let mut input = BufReader::with_capacity(1 << 20, std::io::stdin().lock());
        let mut output = BufWriter::new(std::io::stdout().lock());
        let stats = rtqmdp_serve::serve(&mut policy, &mut input, &mut output)?;
        eprintln!(
            "input ended: {} decisions, {} refused requests",
            stats.decided, stats.refused
        );
        return Ok(ExitCode::SUCCESS);
    };
    let listener = std::net::TcpListener::bind(addr).with_context(|| format!("--listen {addr}"))?;
    let t0 = Instant::now();
    let server = rtqmdp_serve::Server::start(
        &policy,
        listener,
        &limits,
        Arc::new(|e: &Event<'_>| eprintln!("{e}")),
    )?;
    drop(policy);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    eprintln!("{limits} (workers ready in {ms:.0} ms)");
    eprintln!("listening on {}", server.local_addr());
    server.run()?;
    Ok(ExitCode::SUCCESS)
}
