//! Workspace root package. It exists so that the multi-process integration tests in
//! `tests/` compile against the workspace's binaries; it has no code of its own.
