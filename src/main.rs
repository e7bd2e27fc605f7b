//! The `pcresample` command line: `main` -> `try_main` -> exit code (0 ok, 1 failure,
//! 2 usage error, 130 interrupted).

mod args;
mod cli;
mod commands;
mod files;
mod progress;
mod usage;

fn main() {
    // Before any other thread exists (see the function).
    pcresample::gpu::quiet_device_select();
    pcresample::graph::cpu::memory::release_large_blocks();
    // SIGINT / SIGTERM / SIGHUP: remove every half-written output before leaving, so an
    // interrupted run leaves no hidden temporary file (the handler runs on its own thread).
    let _ = ctrlc::set_handler(|| {
        let removed = pcresample::io::staging::remove_all_and_hold();
        let what = if removed == 1 { "file" } else { "files" };
        eprintln!("pcresample: interrupted; removed {removed} unfinished output {what}");
        std::process::exit(130);
    });
    let code = match cli::try_main() {
        Ok(()) => 0,
        Err(e) if usage::is_usage(&e) => {
            eprintln!("pcresample: error: {e:#}\n\nFor more information, try '--help'.");
            2
        }
        Err(e) => {
            eprintln!("pcresample: error: {e:#}");
            1
        }
    };
    std::process::exit(code);
}
