//! The `iom-viz` binary: see [`iom_viz::cli`].

fn main() -> std::process::ExitCode {
    iom_viz::cli::main()
}
