//! The scenarios of every figure and table of the paper, compiled in, in the paper's order.

macro_rules! scenario {
    ($name:literal) => {
        (concat!("data/scenarios/", $name), include_str!(concat!("../../data/scenarios/", $name)))
    };
}

/// `(path, TOML text)` of each shipped scenario.
pub const SCENARIOS: [(&str, &str); 17] = [
    scenario!("fig3.toml"),
    scenario!("fig4.toml"),
    scenario!("fig5.toml"),
    scenario!("fig6.toml"),
    scenario!("fig7.toml"),
    scenario!("fig8.toml"),
    scenario!("fig9.toml"),
    scenario!("fig10.toml"),
    scenario!("fig11.toml"),
    scenario!("table4.toml"),
    scenario!("fig12.toml"),
    scenario!("fig13.toml"),
    scenario!("fig14.toml"),
    scenario!("fig15.toml"),
    scenario!("fig16.toml"),
    scenario!("sec3_7.toml"),
    scenario!("stepped.toml"),
];
