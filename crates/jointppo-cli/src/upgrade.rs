//! `jointppo upgrade FILE`: rewrites a format version 1 checkpoint or policy file (which has
//! no checksum, so no build loads it as it is) as version 2 with its checksum. Run it only on
//! files you trust: nothing can tell whether a version 1 file was edited.

use std::path::PathBuf;

use anyhow::{Context, Result};
use jointppo_policy::container;

#[derive(clap::Args)]
pub struct Args {
    /// The version 1 file (a checkpoint or a policy file).
    file: PathBuf,
    /// Where to write the version 2 file [default: over FILE, whole or not at all].
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: &Args) -> Result<()> {
    let out = args.out.as_ref().unwrap_or(&args.file);
    let format = container::upgrade(&args.file, out)
        .with_context(|| format!("cannot upgrade {}", args.file.display()))?;
    println!(
        "wrote {} (a `{format}`, format version {}, with its checksum)",
        out.display(),
        container::VERSION
    );
    Ok(())
}
