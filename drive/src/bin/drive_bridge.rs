use clap::Parser;

fn main() {
    let args = smiarc_drive::bridge::BridgeArgs::parse();
    std::process::exit(smiarc_drive::bridge::run(args).code());
}
