//! Exit codes and error lines: 0 success, 2 bad input, 1 anything else,
//! 128 + signal for a run a signal stopped; every error is one line.

use std::process::ExitCode;

/// A run stopped by a signal: its exit code (128 + signal), no error line.
#[derive(Debug, thiserror::Error)]
#[error("stopped")]
pub struct Stopped(pub u8);

/// A fault in what the user gave us: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Writes `text` to standard output and flushes it. `println!` panics
/// when stdout cannot take the text (a full disk: `> /dev/full`); this
/// returns the error, which exits 1 with one line like any other fault.
pub fn out(text: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    o.write_all(text.as_bytes())
        .and_then(|()| o.flush())
        .map_err(|e| anyhow::anyhow!("cannot write to standard output: {e}"))
}

/// A bad command line: its one-line message, exit 2.
pub fn clap_failure(e: &clap::Error) -> ExitCode {
    eprintln!("error: {}", one_line(&clap_message(e)));
    ExitCode::from(2)
}

/// A command's result as the process' exit code, printing the error line.
pub fn code(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(Stopped(code)) = e.downcast_ref::<Stopped>() {
                return ExitCode::from(*code);
            }
            eprintln!("error: {}", one_line(&error_chain(&e)));
            if e.downcast_ref::<InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// An error and its causes joined by ": ", each cause only if the
/// message so far does not already say it (our errors name their source).
pub fn error_chain(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
    }
    line
}

/// A clap error as one line: its message, tips and usage joined, without
/// clap's "error: " prefix and "For more information" footer.
pub fn clap_message(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let usage = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("Usage: "))
        .map(|u| format!("usage: {u}"));
    if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        // clap would print the whole help here.
        return match usage {
            Some(u) => format!("a subcommand is required; {u}"),
            None => "a subcommand is required".into(),
        };
    }
    let mut line = String::new();
    for l in text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
    {
        let l = l.strip_prefix("error: ").unwrap_or(l);
        let l = l
            .strip_prefix("Usage: ")
            .map_or(l.to_string(), |u| format!("usage: {u}"));
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') { " " } else { "; " });
        }
        line.push_str(&l);
    }
    line
}

/// Error text as one terminal line: control characters (a newline in a key
/// of a hostile model file, an escape sequence) are shown escaped.
pub fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}
