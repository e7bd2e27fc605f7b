//! The `pcresample` command line: `main` -> `try_main` -> exit code (0 ok, 1 failure,
//! 2 usage error).

mod bench;
mod cli;
mod files;
mod progress;
mod resample;

fn main() {
    let code = match cli::try_main() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("pcresample: error: {e:#}");
            1
        }
    };
    std::process::exit(code);
}
