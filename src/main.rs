//! The `pcresample` command line: `main` -> `try_main` -> exit code (0 ok, 1 failure,
//! 2 usage error, 130 interrupted).

mod args;
mod cli;
mod commands;
mod files;
mod progress;
mod usage;

fn main() {
    quiet_device_select();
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

/// Without a display, Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` tries to
/// reach a Wayland compositor to order the adapters and prints `error: XDG_RUNTIME_DIR is
/// invalid or not set` (twice) on every run, which reads as a failure. The CLI enumerates
/// and ranks adapters itself, so it turns that layer off when no display is set (and the
/// user has not chosen otherwise). Runs first, while the process has a single thread.
fn quiet_device_select() {
    let has_display = ["WAYLAND_DISPLAY", "DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()));
    if !has_display && std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}
