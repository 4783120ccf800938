//! `controller`: the SMI-ARC controller process (see `smiarc_controller::process`).
use clap::Parser;

fn main() {
    let args = smiarc_controller::process::ControllerArgs::parse();
    std::process::exit(smiarc_controller::process::run(args).code());
}
