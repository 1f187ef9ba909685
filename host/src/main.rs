use clap::Parser;

fn main() {
    // A closed pipe (`pilco-host inspect x.wasm | head`) ends the process quietly, as for any
    // Unix tool, instead of a panic in `println!`.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = pilco_host::cli::Cli::parse();
    std::process::exit(pilco_host::cli::main(cli));
}
