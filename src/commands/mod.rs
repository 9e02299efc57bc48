//! One module per subcommand; shared argument groups live here.

/// `println!` for the commands' results, through [`write_stdout`]: a reader that goes away
/// (`mountfrf sweep .. | head -3`) is no failure, and no panic.
macro_rules! outln {
    () => {
        $crate::commands::write_stdout(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::commands::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` through [`write_stdout`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::commands::write_stdout(format_args!($($arg)*))
    };
}

pub mod bench;
pub mod calibrate;
pub mod compare;
pub mod estimate;
pub mod fit;
pub mod interrupt;
pub mod output;
pub mod response_flags;
pub mod run;
pub mod study;
pub mod sweep;
pub mod sweep_print;
pub mod system_flags;

use clap::ValueEnum;
use mountfrf::model::table::MountKind;
use std::io::Write;

/// Whether stdout stopped taking output, and why (`None` for a reader that closed the pipe).
static STDOUT_GONE: std::sync::OnceLock<Option<String>> = std::sync::OnceLock::new();

/// Text to stdout, for [`outln!`] and [`out!`]. When stdout stops taking it, the rest of the
/// output is dropped and the command goes on: the files it writes are still written and its
/// exit code is still the one it returns. A closed pipe (the reader had enough, like `head`) is
/// no error, as in ripgrep; any other write error is reported by [`stdout_error`].
pub fn write_stdout(text: std::fmt::Arguments) {
    if STDOUT_GONE.get().is_some() {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(text).and_then(|()| out.flush()) {
        let why = (e.kind() != std::io::ErrorKind::BrokenPipe).then(|| e.to_string());
        let _ = STDOUT_GONE.set(why);
    }
}

/// The error that stopped the output, other than a closed pipe.
pub fn stdout_error() -> Option<&'static str> {
    STDOUT_GONE.get().and_then(|why| why.as_deref())
}

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    pub code: u8,
    pub error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure { code: 1, error: e.into() }
    }
}

pub fn bad_input(error: impl Into<anyhow::Error>) -> Failure {
    Failure { code: 2, error: error.into() }
}

/// An error of the app with the exit code of its kind.
pub fn app_failure(e: mountfrf::app::inputs::AppError) -> Failure {
    use mountfrf::app::inputs::ErrorKind;
    let code = match e.kind {
        ErrorKind::BadInput => 2,
        ErrorKind::Incomplete => 3,
        ErrorKind::Unverified => 5,
        ErrorKind::Failed => 1,
    };
    Failure { code, error: anyhow::anyhow!(e.message) }
}

/// Which quasi-linear mount model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MountArg {
    /// Eq. (9): k_r, c_r, k_u, m_ie, c_ie.
    InertiaTrack,
    /// Eq. (27): k_r, c_r, k_u, m_ie, c_ie, c_de.
    FreeDecoupler,
}

impl From<MountArg> for MountKind {
    fn from(m: MountArg) -> Self {
        match m {
            MountArg::InertiaTrack => MountKind::InertiaTrack,
            MountArg::FreeDecoupler => MountKind::FreeDecoupler,
        }
    }
}
