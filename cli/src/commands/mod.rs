//! One module per subcommand.

pub mod bench;
pub mod config;
pub mod inspect;
pub mod layout;
