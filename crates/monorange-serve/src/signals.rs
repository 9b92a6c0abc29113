//! How a deployed server stops: the first SIGTERM or SIGINT the orderly way (no new
//! connections, requests in flight finish, streams end), a second one at once.

use crate::{serve, Bound, ServeConfig, ServeError};

/// Resolves on the first SIGTERM or SIGINT; a second one ends the process at once
/// (128 + its number).
pub async fn first_signal() -> std::io::Result<impl std::future::Future<Output = ()>> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate())?;
    let mut int = signal(SignalKind::interrupt())?;
    Ok(async move {
        let name = tokio::select! {
            _ = term.recv() => "SIGTERM",
            _ = int.recv() => "SIGINT",
        };
        eprintln!("monorange: {name}: stopping: no new connections, requests in flight finish (a second signal stops at once)");
        tokio::spawn(async move {
            let code = tokio::select! {
                _ = term.recv() => 143,
                _ = int.recv() => 130,
            };
            eprintln!("monorange: a second signal: stopped at once");
            std::process::exit(code);
        });
    })
}

/// Serves on a runtime of its own until the first signal (see [`serve`]).
pub fn serve_until_signalled(config: ServeConfig, on_ready: impl FnOnce(Bound)) -> Result<(), ServeError> {
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let stop = first_signal().await?;
        serve(config, on_ready, stop).await
    })
}
