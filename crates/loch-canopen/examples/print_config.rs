//! Prints a built-in configuration as TOML: `cargo run -p loch-canopen --example print_config --
//! [one-bus|two-buses|two-buses-fd|one-bus-fd]`.

use loch_canopen::{BusSplit, CanConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let which = std::env::args().nth(1).unwrap_or_else(|| "one-bus".to_owned());
    let config = match which.as_str() {
        "one-bus" => CanConfig::loch(BusSplit::OneBus, false),
        "one-bus-fd" => CanConfig::loch(BusSplit::OneBus, true),
        "two-buses" => CanConfig::loch(BusSplit::TwoBuses, false),
        "two-buses-fd" => CanConfig::loch(BusSplit::TwoBuses, true),
        other => return Err(format!("unknown configuration {other}").into()),
    };
    print!("{}", config.to_toml_string()?);
    Ok(())
}
