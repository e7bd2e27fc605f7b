//! One module per subcommand; `cli.rs` parses the command line and calls them.

pub(crate) mod bench;
pub(crate) mod demo;
pub(crate) mod denoise;
pub(crate) mod eval;
pub(crate) mod eval_extra;
pub(crate) mod generate;
pub(crate) mod info;
pub(crate) mod lod;
pub(crate) mod resample;
pub(crate) mod tiles;
