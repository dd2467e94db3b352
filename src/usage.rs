//! Command-line usage errors (clap's) in the shape of every other error:
//! one line on stderr, exit code 2. Shared by `revctl` and `revctld`.

use std::process::ExitCode;

/// A command-line error as one line `NAME: error: ...`, exit code 2 (help
/// and version are printed as clap prints them).
pub fn error(e: &clap::Error, name: &str) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    let text = e.render().to_string();
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .peekable();
    let first = lines.next().unwrap_or("invalid arguments");
    let first = first.strip_prefix("error:").unwrap_or(first).trim();
    // "the following required arguments were not provided:" lists them
    // on the next lines.
    let mut first = first.to_owned();
    if first.ends_with(':') {
        let mut listed = Vec::new();
        while let Some(l) = lines.next_if(|l| l.starts_with('-') || l.starts_with('<')) {
            listed.push(l);
        }
        if !listed.is_empty() {
            first = format!("{} {}", first, listed.join(", "));
        }
    }
    let tips: Vec<&str> = lines.filter(|l| l.starts_with("tip:")).collect();
    let tips = if tips.is_empty() {
        String::new()
    } else {
        format!("; {}", tips.join("; "))
    };
    eprintln!("{name}: error: {first}{tips} (see '--help')");
    ExitCode::from(2)
}
