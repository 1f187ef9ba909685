use clap::Parser;

fn main() {
    let cli = pilco_host::cli::Cli::parse();
    std::process::exit(pilco_host::cli::main(cli));
}
