//! `identifier`: the set-membership identifier process (see `smiarc_identifier::process`).
use clap::Parser;

fn main() {
    let args = smiarc_identifier::process::IdentifierArgs::parse();
    std::process::exit(smiarc_identifier::process::run(args).code());
}
