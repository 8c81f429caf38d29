use anyhow::Result;
use fuzzy_lqr_sitl::config;
use fuzzy_lqr_sitl::sim::experiment::{run_scenario, Scenario};
fn main() -> Result<()> {
    let sets: Vec<String> = std::env::args().skip(2).collect();
    let cfg = config::load(None, &sets)?;
    let sc = if std::env::args().nth(1).as_deref() == Some("fault") { Scenario::Fault } else { Scenario::Step };
    let res = run_scenario(&cfg, sc, None, |_| {})?;
    for r in &res {
        println!("{:18} {}", r.name, serde_json::to_string(&r.metrics)?);
    }
    Ok(())
}
