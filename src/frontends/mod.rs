//! Layer 7 (docs/architecture.md, "Layers"): what a user runs — the command line, the bench,
//! the inspector.

pub mod bench;
pub mod cli;
pub mod view;
