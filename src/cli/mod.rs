//! The commands' bodies, one module per front end. Each turns parsed
//! flags into a library call and library errors into [`InputError`] (exit
//! 2) or plain errors (exit 1); `main.rs` holds the flag types and the
//! dispatch.

pub mod bench;
pub mod exit;
pub mod experiment;
pub mod inspect;
pub mod live;
pub mod parse;
pub mod render;
pub mod run;
pub mod sweep;

pub use exit::{out, InputError, Stopped};

/// Refuses an input that is not a regular file (a FIFO would block the
/// read, a device never end).
pub fn regular_input(file: &std::path::Path) -> Result<(), InputError> {
    match std::fs::metadata(file) {
        Ok(m) if !m.is_file() => Err(InputError(format!(
            "{}: not a regular file",
            file.display()
        ))),
        _ => Ok(()),
    }
}
