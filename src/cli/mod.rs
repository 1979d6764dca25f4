//! One file per subcommand (being written).
