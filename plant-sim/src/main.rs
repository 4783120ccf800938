//! `plant-sim`: the simulated plant process (see `smiarc_plant::process`).
use clap::Parser;

fn main() {
    let args = smiarc_plant::process::PlantArgs::parse();
    std::process::exit(smiarc_plant::process::run(args).code());
}
