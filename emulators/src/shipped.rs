//! Loading a scenario: a shipped one by name (built into the binary, so it runs from any
//! directory) or a scenario file, its layout resolved relative to the file.

use std::path::{Path, PathBuf};

use stretchcap_sensor::mesh::{MeshParams, build_mesh};
use stretchcap_sensor::{Layout, SensorMesh};
use stretchcap_sim::scenario::spec::ScenarioSpec;

/// The shipped scenarios, by name, as text.
pub const SCENARIOS: [(&str, &str); 7] = [
    ("balloon", include_str!("../../config/scenarios/balloon.toml")),
    ("elbow", include_str!("../../config/scenarios/elbow.toml")),
    ("wrist", include_str!("../../config/scenarios/wrist.toml")),
    ("forearm", include_str!("../../config/scenarios/forearm.toml")),
    ("biceps", include_str!("../../config/scenarios/biceps.toml")),
    ("poke", include_str!("../../config/scenarios/poke.toml")),
    ("strings", include_str!("../../config/scenarios/strings.toml")),
];

/// The shipped layouts, by the file name scenarios refer to them with.
pub const LAYOUTS: [(&str, &str); 3] = [
    ("paper-3x2.toml", include_str!("../../config/sensors/paper-3x2.toml")),
    ("prototype-92.toml", include_str!("../../config/sensors/prototype-92.toml")),
    ("biceps-144.toml", include_str!("../../config/sensors/biceps-144.toml")),
];

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// Neither a shipped name nor a readable file.
    #[error("no scenario {0:?}: not a shipped scenario ({names}) nor a file", names = shipped_names())]
    Unknown(String),
    /// The scenario file is malformed.
    #[error(transparent)]
    Config(#[from] stretchcap_settings::ConfigError),
    /// The layout file could not be read.
    #[error("{file}: cannot read the layout: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The layout is invalid.
    #[error(transparent)]
    Layout(#[from] stretchcap_sensor::LayoutError),
    /// The layout cannot be meshed.
    #[error("{file}: cannot mesh the layout: {source}")]
    Mesh {
        /// The layout file.
        file: String,
        /// Why.
        #[source]
        source: stretchcap_sensor::mesh::MeshError,
    },
}

fn shipped_names() -> String {
    SCENARIOS.iter().map(|s| s.0).collect::<Vec<_>>().join(", ")
}

/// A scenario with its layout, mesh and the layout's text (stored in sessions).
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    /// The scenario.
    pub spec: ScenarioSpec,
    /// The layout.
    pub layout: Layout,
    /// The layout's TOML text.
    pub layout_toml: String,
    /// The layout's mesh.
    pub mesh: SensorMesh,
}

/// Loads `name_or_path` (a shipped name or a file), with `layout` overriding its layout.
pub fn load_scenario(name_or_path: &str, layout: Option<&Path>) -> Result<LoadedScenario, LoadError> {
    let (spec, base): (ScenarioSpec, Option<PathBuf>) =
        if let Some((name, text)) = SCENARIOS.iter().find(|s| s.0 == name_or_path) {
            (stretchcap_settings::parse_toml(text, Path::new(&format!("<shipped>/{name}.toml")))?, None)
        } else if Path::new(name_or_path).is_file() {
            let path = Path::new(name_or_path);
            (stretchcap_settings::load_toml(path)?, Some(path.parent().map(Path::to_path_buf).unwrap_or_default()))
        } else {
            return Err(LoadError::Unknown(name_or_path.to_string()));
        };
    let (layout_toml, file) = match (layout, &base) {
        (Some(path), _) => (read(path)?, path.display().to_string()),
        (None, Some(dir)) => {
            let path = dir.join(&spec.layout);
            (read(&path)?, path.display().to_string())
        }
        (None, None) => {
            let name =
                Path::new(&spec.layout).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            match LAYOUTS.iter().find(|l| l.0 == name) {
                Some((_, text)) => (text.to_string(), format!("<shipped>/{name}")),
                None => return Err(LoadError::Unknown(spec.layout.clone())),
            }
        }
    };
    let layout = Layout::from_toml(&layout_toml, &file)?;
    let mesh = build_mesh(&layout, MeshParams::default()).map_err(|source| LoadError::Mesh { file, source })?;
    Ok(LoadedScenario { spec, layout, layout_toml, mesh })
}

fn read(path: &Path) -> Result<String, LoadError> {
    std::fs::read_to_string(path).map_err(|source| LoadError::Read { file: path.to_path_buf(), source })
}
