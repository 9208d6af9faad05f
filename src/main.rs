//! The `iom-viz` binary: see [`iom_viz::cli`]; on wasm32 the web app ([`iom_viz::app`]).

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    iom_viz::cli::main()
}

#[cfg(target_arch = "wasm32")]
fn main() {
    iom_viz::app::web::start();
}
