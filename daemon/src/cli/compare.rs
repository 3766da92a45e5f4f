//! `obqac compare`: placeholder until the baselines land (owned by the baselines change).

/// Arguments of `obqac compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {}

/// Runs the comparison.
pub fn run(_args: &CompareArgs) -> anyhow::Result<()> {
    anyhow::bail!("obqac compare is not implemented yet")
}
