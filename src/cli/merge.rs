//! `celltwin merge DIR... --out DIR`: combine shard outputs into the result set of the unsharded
//! sweep, then summarise it as `sweep` does.

use std::path::PathBuf;

/// Arguments of `merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shard output directories.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The merged output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Write JUnit XML (one test case per scenario × grid point) to FILE.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
}

/// Merge and summarise; exit 1 when an acceptance is not met.
pub fn run(args: &MergeArgs) -> anyhow::Result<i32> {
    let (_, missing) = celltwin::sweep::merge(&args.dirs, &args.out)?;
    if missing > 0 {
        eprintln!("warning: {missing} planned trials are in none of the merged directories");
    }
    super::sweep::finish(&args.out, args.junit.as_deref())
}
