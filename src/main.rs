//! The `iom-viz` binary: the command line ([`iom_viz::cli`]) natively, the web app
//! ([`iom_viz::app`]) on wasm32. Every feature combination builds, so that
//! `--no-default-features` checks and the wasm32 app build (`--features app`) both work.

#[cfg(all(not(target_arch = "wasm32"), feature = "cli"))]
fn main() -> std::process::ExitCode {
    iom_viz::cli::main()
}

#[cfg(all(not(target_arch = "wasm32"), not(feature = "cli"), feature = "app"))]
fn main() -> std::process::ExitCode {
    match iom_viz::app::run_native() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("iom-viz: cannot open the app: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(all(
    not(target_arch = "wasm32"),
    not(feature = "cli"),
    not(feature = "app")
))]
fn main() -> std::process::ExitCode {
    eprintln!("iom-viz was built without the `cli` and `app` features");
    std::process::ExitCode::FAILURE
}

#[cfg(all(target_arch = "wasm32", feature = "app"))]
fn main() {
    iom_viz::app::start_web();
}

#[cfg(all(target_arch = "wasm32", not(feature = "app")))]
fn main() {}
