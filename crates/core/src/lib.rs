//! navscope-core: pure-Rust 2D scan matching with per-iteration meta-data.
pub fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}
