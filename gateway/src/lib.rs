//! # csa-gateway
//!
//! The thin service on the bench host. At this stage it serves the built
//! console (Trunk's `dist/`) and a health check; accounts, the WebSocket API,
//! the plan store and dispatch to the CAN bus come in later issues.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;
use thiserror::Error;
use tower_http::services::{ServeDir, ServeFile};

/// Why the gateway could not start.
#[derive(Debug, Error)]
pub enum StartError {
    /// The console has not been built where we were told to find it.
    #[error("no built console at {0}: run `make run` (or `trunk build --release`) first")]
    NoConsole(PathBuf),
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// What the OS said.
        source: std::io::Error,
    },
}

/// The gateway's reply to `GET /healthz`.
#[derive(Debug, Serialize)]
pub struct Health {
    /// Always `"ok"` when the gateway answers.
    pub status: &'static str,
    /// The gateway's version.
    pub version: &'static str,
}

async fn healthz() -> Json<Health> {
    Json(Health {
        status: "ok",
        version: env!("CARGO_PKG_VERSION"),
    })
}

/// The gateway's routes: the console from `dist` and `/healthz`.
pub fn router(dist: &Path) -> Router {
    let console = ServeDir::new(dist).fallback(ServeFile::new(dist.join("index.html")));
    Router::new()
        .route("/healthz", get(healthz))
        .fallback_service(console)
}

/// A bound gateway, ready to serve.
pub struct Gateway {
    listener: tokio::net::TcpListener,
    router: Router,
}

impl Gateway {
    /// Binds `addr` (port 0 picks a free one) to serve the console in `dist`.
    pub async fn bind(addr: SocketAddr, dist: &Path) -> Result<Self, StartError> {
        if !dist.join("index.html").is_file() {
            return Err(StartError::NoConsole(dist.to_path_buf()));
        }
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|source| StartError::Bind { addr, source })?;
        Ok(Self {
            listener,
            router: router(dist),
        })
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.listener
            .local_addr()
            .expect("a bound listener has an address")
    }

    /// Serves until `shutdown` completes.
    pub async fn serve(
        self,
        shutdown: impl std::future::Future<Output = ()> + Send + 'static,
    ) -> std::io::Result<()> {
        axum::serve(self.listener, self.router)
            .with_graceful_shutdown(shutdown)
            .await
    }
}
