//! Typed errors. Each names what failed and where: the file, the key and the
//! value for input, the nodes and DOFs for a singular model.

use std::path::PathBuf;

/// Everything that can go wrong in vbcv's library.
#[derive(Debug, thiserror::Error)]
pub enum VbcvError {
    /// The TOML could not be parsed, has an unknown key or misses a key.
    #[error("{file}: {message}")]
    Toml {
        /// The input file.
        file: PathBuf,
        /// The TOML parser's message, with line and column.
        message: String,
    },
    /// A value is out of range or inconsistent.
    #[error("{file}: `{key}` = {value}: {reason}")]
    Invalid {
        /// The input file (or `<input>` for in-memory input).
        file: PathBuf,
        /// Dotted key path, e.g. `case.bridge.span`.
        key: String,
        /// The offending value as written.
        value: String,
        /// Why it is refused, and what would be accepted.
        reason: String,
    },
    /// The stiffness matrix is singular: a mechanism or a missing support.
    #[error("singular stiffness (mechanism or missing support): {detail}; free DOFs: {}", free_dofs.join(", "))]
    Singular {
        /// What was found.
        detail: String,
        /// The nodes and DOFs that can move without resistance.
        free_dofs: Vec<String>,
    },
    /// More modes were requested than the model can give.
    #[error("{requested} modes requested but the model has only {available} DOFs with mass")]
    TooManyModes {
        /// Modes asked for.
        requested: usize,
        /// Modes available.
        available: usize,
    },
    /// The eigensolver failed, or could not be given the request.
    #[error(
        "{}eigensolver: {detail}",
        .file.as_ref().map(|f| format!("{}: ", f.display())).unwrap_or_default()
    )]
    Eigen {
        /// The input file of the model, once known (see
        /// [`VbcvError::in_file`]).
        file: Option<PathBuf>,
        /// What failed, in one line.
        detail: String,
    },
    /// An input file could not be read: missing, a directory, not UTF-8 or
    /// unreadable. Exit code 2: the input is at fault, nothing is written.
    #[error("{}: cannot read this input: {source}", path.display())]
    Input {
        /// The path as given.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An input file was read but is not what it should be (a corrupt
    /// Parquet file, a manifest that is not JSON). Exit code 2.
    #[error("{}: {detail}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// An output could not be written (I/O). Exit code 3.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path as resolved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An output could not be written (an encoder or a writer failed for
    /// another reason than I/O). Exit code 3.
    #[error("cannot write {}: {detail}", path.display())]
    Write {
        /// The output file or folder.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// The output folder is being written by another vbcv process (its
    /// lock file names the holder). Exit code 3: the output cannot be
    /// written now; nothing in the folder was touched.
    #[error("{}: the folder is in use by another vbcv process ({holder}); wait for it to finish, or, if it is gone, remove {}", dir.display(), lock.display())]
    Locked {
        /// The output folder.
        dir: PathBuf,
        /// The lock file in it (named by the io layer's folder lock).
        lock: PathBuf,
        /// Who holds the lock (pid, host, start time), as recorded.
        holder: String,
    },
    /// An internal invariant failed: a bug in vbcv. Exit code 1.
    #[error("internal error: {0}")]
    Internal(String),
}

/// Short alias for results of the library.
pub type Result<T, E = VbcvError> = std::result::Result<T, E>;

/// A value refused during validation, before the file is known; the input
/// layer attaches the file with [`Refusal::in_file`].
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    /// Dotted key path.
    pub key: String,
    /// The value as written.
    pub value: String,
    /// The reason.
    pub reason: String,
}

impl Refusal {
    /// A refusal of `key = value` for `reason`.
    pub fn new(
        key: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Self {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// Attach the file the value came from.
    pub fn in_file(self, file: impl Into<PathBuf>) -> VbcvError {
        VbcvError::Invalid {
            file: file.into(),
            key: self.key,
            value: self.value,
            reason: self.reason,
        }
    }
}

impl VbcvError {
    /// An eigensolver error whose file is not yet known.
    pub fn eigen(detail: impl Into<String>) -> Self {
        VbcvError::Eigen {
            file: None,
            detail: detail.into(),
        }
    }

    /// Name the input file in an error raised by the model layer, which does
    /// not know it: an eigensolver error without a file, or a refusal of
    /// `<model>` or `<input>`. Other errors are returned unchanged.
    pub fn in_file(self, source: &std::path::Path) -> Self {
        match self {
            VbcvError::Eigen { file: None, detail } => VbcvError::Eigen {
                file: Some(source.to_path_buf()),
                detail,
            },
            VbcvError::Invalid {
                file,
                key,
                value,
                reason,
            } if file.as_os_str() == "<model>" || file.as_os_str() == "<input>" => {
                VbcvError::Invalid {
                    file: source.to_path_buf(),
                    key,
                    value,
                    reason,
                }
            }
            other => other,
        }
    }

    /// The process exit code for this error (see the README): 2 for bad
    /// input or a model that cannot be analysed, 3 for an output that could
    /// not be written, 1 for an internal error.
    pub fn exit_code(&self) -> i32 {
        match self {
            VbcvError::Io { .. } | VbcvError::Write { .. } | VbcvError::Locked { .. } => 3,
            VbcvError::Internal(_) => 1,
            VbcvError::Toml { .. }
            | VbcvError::Invalid { .. }
            | VbcvError::Singular { .. }
            | VbcvError::TooManyModes { .. }
            | VbcvError::Eigen { .. }
            | VbcvError::Input { .. }
            | VbcvError::BadFile { .. } => 2,
        }
    }
}
