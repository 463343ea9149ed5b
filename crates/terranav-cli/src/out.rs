//! Standard output that reports a failed write instead of panicking, and
//! error chains printed with each cause once.
//!
//! Every command prints through [`outln!`] / [`out!`], which return a
//! [`StdoutError`] on a failed write (`println!` would panic). When the
//! reader of a pipe goes away (`terranav … | head -1`) the write fails
//! with `BrokenPipe`; `main` then ends the program quietly with status 0,
//! as ripgrep does: the reader has all it asked for, so this is not an
//! error (see [`is_closed_stdout`]).

use std::fmt;
use std::io::{self, Write};

/// A write to standard output failed (e.g. the pipe's reader has exited).
#[derive(Debug)]
pub struct StdoutError(pub io::Error);

impl fmt::Display for StdoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cannot write to standard output: {}", self.0)
    }
}

impl std::error::Error for StdoutError {}

/// Writes `args` to standard output (locked, then flushed so a closed pipe
/// is seen at once).
///
/// # Errors
/// [`StdoutError`] when the write or the flush fails.
pub fn write(args: fmt::Arguments<'_>) -> Result<(), StdoutError> {
    let mut out = io::stdout().lock();
    out.write_fmt(args)
        .and_then(|()| out.flush())
        .map_err(StdoutError)
}

/// `println!` that returns a [`StdoutError`] instead of panicking.
macro_rules! outln {
    () => {
        $crate::out::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::out::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that returns a [`StdoutError`] instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::out::write(format_args!($($arg)*))
    };
}

pub(crate) use {out, outln};

/// `true` when `err` is (or was caused by) a write to standard output that
/// failed because its reader has gone: the program should end quietly.
pub fn is_closed_stdout(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause
            .downcast_ref::<StdoutError>()
            .is_some_and(|e| e.0.kind() == io::ErrorKind::BrokenPipe)
    })
}

/// The error and its causes as one line, `outer: cause: root cause`, with
/// each message once: a cause whose text its parent already ends with (a
/// library error that prints its source inside its own message, as
/// `cannot decode image x.png: no lzw end code found` does) is not
/// repeated.
pub fn chain(err: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut parent = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        let repeated = !parent.is_empty() && (parent.ends_with(&text) || text.is_empty());
        if !repeated {
            parts.push(text.clone());
        }
        parent = text;
    }
    parts.join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Embeds(io::Error);

    impl fmt::Display for Embeds {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "cannot decode image x.png: {}", self.0)
        }
    }

    impl std::error::Error for Embeds {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn each_cause_is_printed_once() {
        let root = io::Error::other("no lzw end code found");
        let err = anyhow::Error::new(Embeds(root)).context("frame x.png");
        // anyhow's own `{:#}` repeats the embedded cause.
        assert_eq!(
            format!("{err:#}"),
            "frame x.png: cannot decode image x.png: no lzw end code found: no lzw end code found"
        );
        assert_eq!(
            chain(&err),
            "frame x.png: cannot decode image x.png: no lzw end code found"
        );
        // Causes that do not repeat are all kept.
        let plain = anyhow::anyhow!("root").context("middle").context("outer");
        assert_eq!(chain(&plain), "outer: middle: root");
    }

    #[test]
    fn only_a_broken_stdout_pipe_is_quiet() {
        let closed = anyhow::Error::new(StdoutError(io::Error::from(io::ErrorKind::BrokenPipe)))
            .context("printing the table");
        assert!(is_closed_stdout(&closed));
        let full = anyhow::Error::new(StdoutError(io::Error::other("disk full")));
        assert!(!is_closed_stdout(&full));
        // A broken pipe elsewhere (a socket, a child process) is an error.
        let socket = anyhow::Error::new(io::Error::from(io::ErrorKind::BrokenPipe));
        assert!(!is_closed_stdout(&socket));
    }
}
