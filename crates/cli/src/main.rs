//! `rtqmdp`: a thin command-line front end over the rtqmdp library crates.

fn main() -> anyhow::Result<()> {
    Ok(())
}
