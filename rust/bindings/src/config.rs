//! The env's config as one JSON object: the `SceneConfig` sections plus a `task` section, its
//! validation exposed to Python (`validate_config`, `default_config_json`), and the string
//! spellings of the force source and action mode.

use env_core::{ActionMode, ConfigError, ForceSource, SceneConfig, TaskConfig};
use pyo3::prelude::*;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

use crate::error::IntoPy;

/// A parsed, validated scene + task.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EnvConfig {
    pub scene: SceneConfig,
    pub task: TaskConfig,
}

fn parse_section<T: DeserializeOwned>(prefix: &str, value: Value) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let field = match (prefix, path.as_str()) {
            (p, ".") => p.trim_end_matches('.').to_owned(),
            ("", _) => path,
            (p, _) => format!("{p}{path}"),
        };
        let field = if field.is_empty() { "config".to_owned() } else { field };
        ConfigError::new(field, e.into_inner().to_string())
    })
}

impl EnvConfig {
    /// Parses `{<scene sections>..., "task": {...}}`; missing keys take the paper's defaults,
    /// unknown keys are errors that name them.
    pub fn from_json(text: &str) -> Result<Self, ConfigError> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| ConfigError::new("config", format!("not valid JSON: {e}")))?;
        let Value::Object(mut obj) = value else {
            return Err(ConfigError::new("config", "must be a JSON object"));
        };
        let task = obj.remove("task").unwrap_or_else(|| Value::Object(Map::new()));
        let scene: SceneConfig = parse_section("", Value::Object(obj))?;
        let task: TaskConfig = parse_section("task.", task)?;
        scene.validate()?;
        task.validate()?;
        Ok(Self { scene, task })
    }

    pub fn to_json(&self) -> String {
        let mut v = serde_json::to_value(&self.scene).unwrap_or(Value::Null);
        if let Value::Object(obj) = &mut v {
            obj.insert("task".to_owned(), serde_json::to_value(&self.task).unwrap_or(Value::Null));
        }
        v.to_string()
    }

    /// `from_json` of `text`, or the default config when there is none.
    pub fn from_json_or_default(text: Option<&str>) -> PyResult<Self> {
        text.map_or_else(|| Ok(Self::default()), |t| Self::from_json(t).py_err())
    }

    pub fn default_json() -> String {
        Self::default().to_json()
    }
}

/// Checks a config (JSON object; missing keys take the defaults) and returns it in full, every
/// key filled, as compact JSON; a bad, unknown or inconsistent value raises `ConfigError` whose
/// `.field` names it.
#[pyfunction]
pub fn validate_config(config_json: &str) -> PyResult<String> {
    Ok(EnvConfig::from_json(config_json).py_err()?.to_json())
}

/// The full default config as compact JSON.
#[pyfunction]
pub fn default_config_json() -> String {
    EnvConfig::default_json()
}

/// The config sections that sensor build `name` sets (`tactip.skin_lag_s`, `tactip.skin_memory`,
/// `tactip.drift`, `camera.lighting_drift`), as compact JSON to merge over a config; an unknown
/// name raises `ConfigError` naming the builds there are.
#[pyfunction]
pub fn sensor_preset_json(name: &str) -> PyResult<String> {
    let cfg = SceneConfig::default().with_sensor(name).py_err()?;
    let overlay = serde_json::json!({
        "tactip": {
            "skin_lag_s": cfg.tactip.skin_lag_s,
            "skin_memory": cfg.tactip.skin_memory,
            "drift": cfg.tactip.drift,
        },
        "camera": { "lighting_drift": cfg.camera.lighting_drift },
    });
    Ok(overlay.to_string())
}

pub fn parse_source(name: &str) -> Result<ForceSource, ConfigError> {
    match name {
        "oracle" => Ok(ForceSource::Oracle),
        "ft" => Ok(ForceSource::Ft),
        "external" => Ok(ForceSource::External),
        other => Err(ConfigError::new(
            "force_source",
            format!("`{other}` is not one of \"oracle\", \"ft\", \"external\""),
        )),
    }
}

pub fn source_name(s: ForceSource) -> &'static str {
    match s {
        ForceSource::Oracle => "oracle",
        ForceSource::Ft => "ft",
        ForceSource::External => "external",
    }
}

pub fn parse_mode(name: &str) -> Result<ActionMode, ConfigError> {
    match name {
        "velocity" => Ok(ActionMode::Velocity),
        "residual" => Ok(ActionMode::Residual),
        other => Err(ConfigError::new(
            "action_mode",
            format!("`{other}` is not one of \"velocity\", \"residual\""),
        )),
    }
}

pub fn mode_name(m: ActionMode) -> &'static str {
    match m {
        ActionMode::Velocity => "velocity",
        ActionMode::Residual => "residual",
    }
}
