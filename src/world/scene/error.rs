use std::path::{Path, PathBuf};

/// A scene that cannot be loaded: always names the file, and the line or node where known.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct SceneError {
    pub path: PathBuf,
    pub message: String,
}

impl SceneError {
    pub fn new(path: &Path, message: impl Into<String>) -> Self {
        SceneError { path: path.to_path_buf(), message: message.into() }
    }

    /// The same error, saying which file (a TOML scene) and key led to the file it names.
    pub fn referenced_by(mut self, referrer: &Path, key: &str) -> Self {
        self.message = format!("{} (referenced by {} {key})", self.message, referrer.display());
        self
    }
}
