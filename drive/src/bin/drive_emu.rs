use clap::Parser;

fn main() {
    let args = smiarc_drive::emu_process::EmuArgs::parse();
    std::process::exit(smiarc_drive::emu_process::run(args).code());
}
