//! `rosin render` (in progress).

use crate::CliError;

/// Arguments of `rosin render`.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Runs the subcommand.
pub fn run(_args: Args) -> Result<(), CliError> {
    Err(CliError::other("not yet available"))
}
