//! Diagnostic lines on stderr, one `write(2)` per line.
//!
//! Several processes of a run share one stderr. `eprintln!` writes a line in pieces (stderr is
//! unbuffered, and each formatted argument is its own write), so two processes warning at the
//! same moment interleave mid-line. A line formatted first and written whole is atomic on a pipe
//! or terminal up to `PIPE_BUF` (4 KiB), which every diagnostic here is far below.

use std::io::Write;

/// Writes `line` and a newline to stderr in one write. Errors (a closed stderr) are ignored, as
/// `eprintln!` would not be: a diagnostic must never end a process.
pub fn write_line(line: std::fmt::Arguments<'_>) {
    let mut text = line.to_string();
    text.push('\n');
    let _ = std::io::stderr().lock().write_all(text.as_bytes());
}

/// `eprintln!`, but the whole line in one write (see the module header).
#[macro_export]
macro_rules! diag {
    ($($arg:tt)*) => {
        $crate::diag::write_line(format_args!($($arg)*))
    };
}
