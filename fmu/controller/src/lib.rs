//! The controller FMU (work in progress).
