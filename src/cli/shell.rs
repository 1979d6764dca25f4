//! `moodcast completions SHELL` and `moodcast man`: shell completions and the manual
//! page, generated from the command line's own definition (clap_complete, clap_mangen),
//! so they never disagree with `--help`.

use anyhow::Context;
use std::io::Write;
use std::path::PathBuf;

/// Prints a completion script for a shell.
///
/// Examples:
///   moodcast completions bash > ~/.local/share/bash-completion/completions/moodcast
///   moodcast completions zsh > ~/.zfunc/_moodcast     # with `fpath+=~/.zfunc` in ~/.zshrc
///   moodcast completions fish > ~/.config/fish/completions/moodcast.fish
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct CompletionsArgs {
    /// The shell: bash, zsh, fish, elvish or powershell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Prints the manual page (roff) on stdout, or with `--dir` writes one page per command.
///
/// Examples:
///   moodcast man > moodcast.1                         # then: man -l moodcast.1
///   moodcast man --dir ~/.local/share/man/man1         # moodcast.1, moodcast-stream.1, ...
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct ManArgs {
    /// Write moodcast.1 and a page per subcommand (moodcast-stream.1, ...) into DIR
    /// (created if missing) instead of printing moodcast.1.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
}

/// Writes the completion script of `cmd` (the whole command line, `Cli::command()`) for
/// `args.shell` to stdout.
pub fn completions(args: CompletionsArgs, mut cmd: clap::Command) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    clap_complete::generate(args.shell, &mut cmd, "moodcast", &mut out);
    out.flush().context("writing the completions to stdout")
}

/// Writes the manual page(s) of `cmd` (the whole command line, `Cli::command()`).
pub fn man(args: ManArgs, cmd: clap::Command) -> anyhow::Result<()> {
    match args.dir {
        Some(dir) => {
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            clap_mangen::generate_to(cmd, &dir)
                .with_context(|| format!("writing the manual pages into {}", dir.display()))?;
            tracing::info!("manual pages written to {}", dir.display());
            Ok(())
        }
        None => {
            let mut out = std::io::stdout().lock();
            clap_mangen::Man::new(cmd)
                .render(&mut out)
                .context("writing the manual page to stdout")?;
            out.flush().context("writing the manual page to stdout")
        }
    }
}
