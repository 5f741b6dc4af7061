//! `csa-gateway`: serve the csa console on the bench host.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use csa_gateway::Gateway;

/// Serves the csa console and, in later versions, talks to the bench.
#[derive(Debug, Parser)]
#[command(
    version,
    about,
    after_help = "Example:\n  csa-gateway --bind 127.0.0.1:8080 --dist dist"
)]
struct Args {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: SocketAddr,
    /// The built console (Trunk's output folder).
    #[arg(long, default_value = "dist")]
    dist: PathBuf,
}

#[tokio::main]
async fn main() -> ExitCode {
    let args = Args::parse();
    let gateway = match Gateway::bind(args.bind, &args.dist).await {
        Ok(g) => g,
        Err(e) => {
            eprintln!("csa-gateway: {e}");
            return ExitCode::FAILURE;
        }
    };
    println!(
        "csa-gateway: console at http://{}/ (Ctrl-C to stop)",
        gateway.local_addr()
    );
    let shutdown = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    match gateway.serve(shutdown).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("csa-gateway: {e}");
            ExitCode::FAILURE
        }
    }
}
