//! # csa-gateway
//!
//! The thin service on the bench host. It serves the built console, signs
//! users in (operator, approver, viewer), takes plans over a WebSocket,
//! verifies each one again with `csa-core` against the bench, keeps plans,
//! decisions, dispatches and an audit log in SQLite, enforces the approval
//! rules (four eyes, approvals bound to the plan's hash, stale after the
//! bench moves) and dispatches approved plans to the positioners over CAN
//! (`csa-can`: SocketCAN, or the simulated bench by default).
//!
//! - [`config`]: the TOML file and flags.
//! - [`store`]: the SQLite record.
//! - [`accounts`]: password hashes, session tokens.
//! - [`review`]: the server-side verification of a submitted plan.
//! - [`rules`]: who may do what; the approval rules.
//! - [`actions`]: what each WebSocket request does.
//! - [`mod@bench`]: the bus (simulated bench or SocketCAN) and dispatches
//!   on it.
//! - [`http`], [`ws`]: the routes and one WebSocket connection.

pub mod accounts;
pub mod actions;
pub mod app;
pub mod bench;
pub mod config;
pub mod http;
pub mod review;
pub mod rules;
pub mod store;
pub mod ws;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use csa_core::api::Role;
use thiserror::Error;

pub use config::Config;
pub use http::Health;

use app::{App, now_ms};
use store::{Store, User};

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
    /// A setting is wrong.
    #[error("{0}")]
    Config(String),
    /// The database could not be opened or read.
    #[error("{0}")]
    Store(#[from] store::StoreError),
}

/// The demo accounts made by `demo = true`, with their fresh passwords.
pub type DemoAccounts = Vec<(String, Role, String)>;

/// A bound gateway, ready to serve.
pub struct Gateway {
    listener: tokio::net::TcpListener,
    app: Arc<App>,
    demo: DemoAccounts,
}

/// The database file in a data directory.
pub fn database_path(data_dir: &std::path::Path) -> PathBuf {
    data_dir.join("csa-gateway.db")
}

impl Gateway {
    /// Opens the store, restores the bench and binds `config.bind` (port 0
    /// picks a free one).
    pub async fn open(config: Config) -> Result<Self, StartError> {
        config.validate().map_err(StartError::Config)?;
        if !config.dist.join("index.html").is_file() {
            return Err(StartError::NoConsole(config.dist.clone()));
        }
        let plane = config.plane().map_err(StartError::Config)?;
        std::fs::create_dir_all(&config.data_dir).map_err(|e| {
            StartError::Config(format!("data directory {}: {e}", config.data_dir.display()))
        })?;
        let mut store = Store::open(&database_path(&config.data_dir))?;
        let robots: Vec<u32> = plane.robots.iter().map(|r| r.id).collect();
        let bench = bench::restore(&mut store, &robots).map_err(StartError::Config)?;
        let demo = if config.demo {
            demo_accounts(&mut store)?
        } else {
            Vec::new()
        };
        let addr = config.bind;
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|source| StartError::Bind { addr, source })?;
        let local = listener
            .local_addr()
            .map_err(|source| StartError::Bind { addr, source })?;
        let origins = config.origins(local);
        let (link, sim) =
            bench::open_bus(&config, &plane, &bench.positions).map_err(StartError::Config)?;
        let app = Arc::new(App::new(config, plane, origins, store, bench, link, sim));
        bench::read_at_start(&app).await?;
        Ok(Self {
            listener,
            app,
            demo,
        })
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> SocketAddr {
        self.listener
            .local_addr()
            .expect("a bound listener has an address")
    }

    /// The demo accounts and their passwords (empty without `demo`).
    pub fn demo_accounts(&self) -> &DemoAccounts {
        &self.demo
    }

    /// Serves until `shutdown` completes.
    pub async fn serve(
        self,
        shutdown: impl std::future::Future<Output = ()> + Send + 'static,
    ) -> std::io::Result<()> {
        let router = http::router(self.app.clone(), &self.app.config.dist);
        axum::serve(self.listener, router)
            .with_graceful_shutdown(shutdown)
            .await
    }
}

/// One account per role, named after it, each with a new password (the
/// old demo password stops working). A real account of the same name is
/// left alone.
fn demo_accounts(store: &mut Store) -> Result<DemoAccounts, StartError> {
    let mut made = Vec::new();
    for role in [Role::Operator, Role::Approver, Role::Viewer] {
        let name = role.name().to_string();
        let password = accounts::demo_password();
        let hash = accounts::hash_password(&password);
        match store.user(&name)? {
            Some(u) if !u.demo => continue,
            Some(_) => store.set_password(&name, &hash, now_ms())?,
            None => store.add_user(
                &User {
                    name: name.clone(),
                    role,
                    password_hash: hash,
                    demo: true,
                },
                now_ms(),
            )?,
        }
        made.push((name, role, password));
    }
    Ok(made)
}
