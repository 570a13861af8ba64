//! The `primo` binary: parses arguments, calls the library and prints (see `cli`).

mod cli;

fn main() {
    std::process::exit(cli::main());
}
