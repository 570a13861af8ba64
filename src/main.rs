//! The `primo` binary: a thin layer over the library (see `primo::cli`).

fn main() {
    std::process::exit(primo::cli::main());
}
