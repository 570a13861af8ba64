//! The `primo` binary: a thin layer over the library (see `primo::cli`).

use clap::Parser;

fn main() {
    let cli = primo::cli::Cli::parse();
    if let Err(f) = primo::cli::run(cli) {
        eprintln!("primo: {}", f.message);
        std::process::exit(f.code);
    }
}
