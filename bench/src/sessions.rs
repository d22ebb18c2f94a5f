//! `bench sessions`: `GET /sessions` of the capture service over a folder of many sessions,
//! the first listing (every finished session read from its files) and the listings after it
//! (from the service's cache of finished sessions).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use stretchcap_emulators::world::WorldSpec;
use stretchcap_service::service::{Service, ServiceSetup};
use stretchcap_settings::SessionConfig;
use stretchcap_stages::lab::LabLayout;
use stretchcap_workflows::simulate::{SimulateSpec, simulate};
use stretchcap_workflows::{Context, Quiet};

use crate::Table;

/// `bench sessions`' figures.
#[derive(Debug, Clone, Serialize)]
pub struct SessionsFigures {
    /// Sessions in the folder (copies of one simulated take).
    pub sessions: usize,
    /// Streams per session.
    pub streams_per_session: usize,
    /// Sessions per page.
    pub page: usize,
    /// The first listing of every session, page after page: each read from its files, ms.
    pub first_listing_ms: f64,
    /// Listing every session again, page after page, median over the repeats, ms.
    pub listing_ms_median: f64,
    /// The same, 95th percentile, ms.
    pub listing_ms_p95: f64,
    /// Repeats.
    pub repeats: usize,
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.path().is_dir() {
            copy_dir(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), target)?;
        }
    }
    Ok(())
}

/// Lists every session of `service`, page after page, as the handler serializes them.
fn list_all(service: &Service, page: usize) -> stretchcap_workflows::Result<usize> {
    let mut after: Option<String> = None;
    let mut n = 0;
    loop {
        let (sessions, next) = service
            .list_page(after.as_deref(), page)
            .map_err(|r| stretchcap_workflows::Error::msg(format!("listing: {}", r.message)))?;
        // What the handler sends.
        std::hint::black_box(serde_json::to_vec(&sessions)?);
        n += sessions.len();
        match next {
            Some(id) => after = Some(id),
            None => return Ok(n),
        }
    }
}

/// `bench sessions`: `count` sessions (a 3 s simulated wrist take copied), listed in pages
/// of `page` by the service, `repeats` times after the first listing.
pub fn run(count: usize, page: usize, repeats: usize) -> stretchcap_workflows::Result<SessionsFigures> {
    let root = std::env::temp_dir().join(format!("stretchcap-bench-sessions-{}", std::process::id()));
    let out = root.join("sessions");
    let take = root.join("take");
    let mut world = WorldSpec::shipped("wrist");
    world.duration = Some(3.0);
    let spec = SimulateSpec { world, out: take.clone(), overwrite: false, no_c3d: true, json: false, quiet: true };
    simulate(&spec, &Quiet)?;
    let streams_per_session = stretchcap_sessions::stream_names(&take)?.len();
    for i in 0..count {
        copy_dir(&take, &out.join(format!("s-{i:05}"))).with_context(|| format!("copying {}", take.display()))?;
    }
    let figures = measure(&out, count, page, repeats, streams_per_session);
    std::fs::remove_dir_all(&root).ok();
    figures
}

fn measure(
    out: &Path,
    count: usize,
    page: usize,
    repeats: usize,
    streams_per_session: usize,
) -> stretchcap_workflows::Result<SessionsFigures> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sensors/prototype-92.toml");
    let toml = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let layout = stretchcap_sensor::Layout::from_toml(&toml, "prototype-92.toml")?;
    let config = SessionConfig::new("bench", out);
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let service = rt.block_on(Service::start(ServiceSetup {
        config: Arc::new(config),
        layout: LabLayout { layout, toml },
        mocap: false,
        clock: stretchcap_schemas::SystemClock::shared(),
        token: None,
    }));
    let t = Instant::now();
    let listed = list_all(&service, page)?;
    let first_listing_ms = t.elapsed().as_secs_f64() * 1e3;
    stretchcap_workflows::ensure!(listed == count, "listed {listed} sessions of {count}");
    let mut times = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        list_all(&service, page)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times.get(((times.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN);
    rt.block_on(service.shutdown("bench"));
    Ok(SessionsFigures {
        sessions: count,
        streams_per_session,
        page,
        first_listing_ms,
        listing_ms_median: at(0.5),
        listing_ms_p95: at(0.95),
        repeats,
    })
}

impl Table for SessionsFigures {
    fn write_table(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        row!(out, "| sessions | streams each | page | first listing | listing again (median / p95) | repeats |");
        row!(out, "|---|---|---|---|---|---|");
        row!(
            out,
            "| {} | {} | {} | {:.0} ms | {:.1} / {:.1} ms | {} |",
            self.sessions,
            self.streams_per_session,
            self.page,
            self.first_listing_ms,
            self.listing_ms_median,
            self.listing_ms_p95,
            self.repeats
        );
        Ok(())
    }
}
