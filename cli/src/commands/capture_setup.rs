//! What `record` and `serve` both read from a lab configuration: the sensor layout, the
//! live sources (serial port, NatNet server) and the graph that records them.

use std::path::Path;

use anyhow::{Context, bail};
use stretchcap_actors::graph::{GraphSpec, OnlineLabeling};
use stretchcap_actors::stages::label_take::{label_params, marker_model};
use stretchcap_actors::stages::natnet_source::NatNetSourceConfig;
use stretchcap_actors::stages::serial_source::SerialSourceConfig;
use stretchcap_config::{BoardSource, MocapSource, SessionConfig};
use stretchcap_label::online::OnlineParams;
use stretchcap_protocol::natnet::NatNetVersion;
use stretchcap_sensor::Layout;
use stretchcap_sensor::physics::Ne555;

/// The sensor of a lab configuration.
pub struct LabLayout {
    /// The layout.
    pub layout: Layout,
    /// Its TOML, recorded into every session's manifest.
    pub toml: String,
}

/// Reads `session.layout` of `config` (read from `file`).
pub fn lab_layout(config: &SessionConfig, file: &Path) -> anyhow::Result<LabLayout> {
    let Some(layout_path) = &config.session.layout else {
        bail!("{}: session.layout: recording needs the sensor layout", file.display());
    };
    let toml = std::fs::read_to_string(layout_path).with_context(|| format!("reading {}", layout_path.display()))?;
    let layout = Layout::from_toml(&toml, &layout_path.display().to_string())?;
    Ok(LabLayout { layout, toml })
}

/// The live sources of a lab configuration.
pub struct LiveSources {
    /// The board's serial port.
    pub serial: SerialSourceConfig,
    /// The NatNet client, if a mocap is configured.
    pub natnet: Option<NatNetSourceConfig>,
}

/// The live sources `config` (read from `file`) names; replays and files are refused with
/// the command that takes them.
pub fn live_sources(config: &SessionConfig, file: &Path) -> anyhow::Result<LiveSources> {
    let serial = match &config.sources.board {
        Some(BoardSource::Serial { port, baud }) => SerialSourceConfig::new(port, *baud),
        Some(BoardSource::Replay { session }) => {
            bail!("sources.board replays {}: use `stretchcap replay {}`", session.display(), session.display())
        }
        None => bail!("{}: sources.board: recording needs the board", file.display()),
    };
    let natnet = match &config.sources.mocap {
        Some(MocapSource::Natnet { server, command_port, data_port, .. }) => {
            let ip: std::net::IpAddr =
                server.parse().with_context(|| format!("sources.mocap.server: {server:?} is not an IP address"))?;
            let bind = if ip.is_loopback() { "127.0.0.1" } else { "0.0.0.0" };
            Some(NatNetSourceConfig::new(
                std::net::SocketAddr::new(ip, *command_port),
                format!("{bind}:{data_port}").parse()?,
                NatNetVersion { major: 4, minor: 1 },
            ))
        }
        Some(MocapSource::Replay { session }) => {
            bail!("sources.mocap replays {}: use `stretchcap replay`", session.display())
        }
        Some(MocapSource::C3d { file }) => {
            bail!(
                "sources.mocap is the C3D file {}: a file is not a live source; import it with `stretchcap import mocap {}`",
                file.display(),
                file.display()
            )
        }
        None => None,
    };
    Ok(LiveSources { serial, natnet })
}

/// The graph that records a live capture of `layout` (with a mocap if `mocap`), labeling
/// online if `[label] online` asks and a mocap is there.
pub fn live_graph(config: &SessionConfig, layout: &Layout, mocap: bool) -> anyhow::Result<GraphSpec> {
    // The sensor's ε_r and dielectric thickness are the simulator's defaults (docs/simulator.md).
    let labeler = if config.label.online && mocap {
        let model = marker_model(layout, config.label.frame_markers).map_err(|e| anyhow::anyhow!("[label]: {e}"))?;
        Some(OnlineLabeling {
            model,
            params: label_params(&config.label),
            online: OnlineParams::default(),
            fill: config.label.fill,
        })
    } else {
        None
    };
    Ok(GraphSpec {
        mocap,
        sync_wait_ns: 500_000_000,
        labeler,
        ..GraphSpec::replay(layout, Ne555::default(), 2.8, 0.2, NatNetVersion { major: 4, minor: 1 })
    })
}
