//! Reading a map file: YAML text to [`MapSpec`] to a validated [`Map`].

use std::path::Path;

use crate::error::MapError;
use crate::model::{Map, MapSpec};
use crate::validate;

/// Read, parse and validate the map file at `path`. Every error names the file as given.
pub fn load_map(path: &Path) -> Result<Map, MapError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| MapError::Io {
        file: file.clone(),
        error,
    })?;
    parse_map(&text, &file)
}

/// Parse and validate the YAML text of a map; `source` names it in errors (a file name).
pub fn parse_map(text: &str, source: &str) -> Result<Map, MapError> {
    let spec: MapSpec =
        serde_yaml_ng::from_str(text).map_err(|e| MapError::from_yaml(source, &e))?;
    Map::from_spec(spec, source)
}

impl Map {
    /// Validate `spec` and derive the walls, obstacle polygons, doors and room graph; `source`
    /// names the map in errors. Every problem is reported, not only the first.
    pub fn from_spec(spec: MapSpec, source: &str) -> Result<Map, MapError> {
        validate::build(spec).map_err(|problems| MapError::Invalid {
            file: source.to_string(),
            problems,
        })
    }
}
