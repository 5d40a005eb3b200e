//! What the commands tell people on stderr besides errors: warnings and progress bars.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget};

use platform::Warning;

/// Prints warnings to stderr, at most `limit` of them and a count of the rest.
pub fn print_warnings(warnings: &[Warning], limit: usize) {
    for w in warnings.iter().take(limit) {
        eprintln!("warning: {w}");
    }
    if warnings.len() > limit {
        eprintln!("warning: ... and {} more warnings", warnings.len() - limit);
    }
}

/// A progress bar of `len` steps on stderr, hidden when stderr is not a terminal.
pub fn progress_bar(len: u64) -> ProgressBar {
    ProgressBar::with_draw_target(
        Some(len),
        if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    )
}
