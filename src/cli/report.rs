//! `celltwin report DIR`: one self-contained HTML file of a sweep's results.

use std::path::PathBuf;

/// Arguments of `report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// A sweep (or merged) output directory.
    pub dir: PathBuf,
    /// Where to write the HTML (default: DIR/report.html).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Write the report.
pub fn run(args: &ReportArgs) -> anyhow::Result<i32> {
    let out = args.out.clone().unwrap_or_else(|| args.dir.join("report.html"));
    celltwin::report::write_report(&args.dir, &out)?;
    println!("report: {}", out.display());
    Ok(0)
}
