//! The project's one FMI 2.0 importer, shared by every Rust tool that loads an FMU.

pub mod archive;
