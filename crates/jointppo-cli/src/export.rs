//! `jointppo export`: writes the policy file of a checkpoint (what acting needs: the actor's
//! weights, the observation statistics, the action space, the network; no optimiser, critic or
//! rollout), which `jointppo-policy` (Rust, `jp_policy_*` in C, `jointppo.Policy` in Java)
//! acts with without libtorch.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use jointppo::Agent;

#[derive(clap::Args)]
pub struct Args {
    /// The checkpoint (final.safetensors, checkpoint.safetensors, a committed model, ...).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Where to write the policy file (replaced whole, or left as it was on failure).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> Result<()> {
    let (ckpt, out) = (&args.checkpoint, &args.out);
    match std::fs::metadata(ckpt) {
        Err(e) => bail!("cannot read the checkpoint {}: {e}", ckpt.display()),
        Ok(m) if !m.is_file() => bail!("the checkpoint {} is not a regular file", ckpt.display()),
        Ok(_) => {}
    }
    if out.is_dir() {
        bail!(
            "--out {} is a directory; give the policy file's path (e.g. {})",
            out.display(),
            out.join("policy.safetensors").display()
        );
    }
    if same_file(ckpt, out) {
        bail!(
            "--out {} is the checkpoint itself; not overwriting it",
            out.display()
        );
    }
    let agent = Agent::load(ckpt).with_context(|| {
        format!(
            "cannot export {}: not a usable jointppo checkpoint",
            ckpt.display()
        )
    })?;
    agent
        .export_policy(out)
        .with_context(|| format!("cannot write the policy file {}", out.display()))?;
    let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len());
    println!(
        "wrote {} ({} bytes; the checkpoint has {})",
        out.display(),
        size(out),
        size(ckpt)
    );
    Ok(())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
