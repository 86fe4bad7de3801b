//! Keyword options of the Python envs, read into the Rust configurations. Unknown names and
//! values raise `TypeError` or `ValueError` naming the option.

use pyo3::conversion::FromPyObjectOwned;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use scoutflow_env::{
    AnyEnv, GlobalConfig, GlobalEnv, LocalOptions, LocationEncoding, MoveCost, RoomGen,
    SearchConfig, SearchEnv, TransitConfig, TransitEnv,
};
use scoutflow_vehicle::ModelKind;

use crate::env_err;

const SEARCH_KEYS: &[&str] = &[
    "model",
    "room_gen",
    "random_size",
    "random_shapes",
    "noisy",
    "view_radius",
    "max_steps",
];
const TRANSIT_KEYS: &[&str] = &["model", "noisy", "view_radius", "max_steps", "map_path"];
const GLOBAL_KEYS: &[&str] = &[
    "cost",
    "distance_weight",
    "max_steps",
    "permute",
    "exploring_starts",
    "location",
    "map_path",
];

/// Options as read from a kwargs dict, checked against the names a kind knows.
struct Opts<'py> {
    kind: &'static str,
    dict: Option<Bound<'py, PyDict>>,
}

impl<'py> Opts<'py> {
    fn new(
        kind: &'static str,
        known: &[&str],
        dict: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Self> {
        if let Some(d) = dict {
            for key in d.keys() {
                let name: String = key.extract().map_err(|_| {
                    PyTypeError::new_err(format!("{kind} env options must be named by strings"))
                })?;
                if !known.contains(&name.as_str()) {
                    return Err(PyTypeError::new_err(format!(
                        "unknown option {name:?} for the {kind} env; known: {}",
                        known.join(", ")
                    )));
                }
            }
        }
        Ok(Self {
            kind,
            dict: dict.cloned(),
        })
    }

    fn get<T: FromPyObjectOwned<'py>>(&self, key: &str, what: &str) -> PyResult<Option<T>> {
        let Some(d) = &self.dict else { return Ok(None) };
        match d.get_item(key)? {
            None => Ok(None),
            Some(v) if v.is_none() => Ok(None),
            Some(v) => v.extract::<T>().map(Some).map_err(|_| {
                PyTypeError::new_err(format!(
                    "option {key:?} of the {} env must be {what}, got {}",
                    self.kind,
                    v.get_type()
                        .name()
                        .map_or_else(|_| "?".to_string(), |n| n.to_string())
                ))
            }),
        }
    }

    fn local(&self) -> PyResult<LocalOptions> {
        let mut o = LocalOptions::default();
        if let Some(m) = self.get::<String>("model", "a string")? {
            o.model = m.parse::<ModelKind>().map_err(|_| {
                PyValueError::new_err(format!(
                    "unknown model {m:?}; choose basic, approximate or iris"
                ))
            })?;
        }
        if let Some(b) = self.get::<bool>("noisy", "a bool")? {
            o.noisy = b;
        }
        if let Some(r) = self.get::<f64>("view_radius", "a float")? {
            o.view_radius_m = r;
        }
        if let Some(n) = self.get::<i64>("max_steps", "an int")? {
            o.max_steps = u32::try_from(n).ok().filter(|&n| n > 0).ok_or_else(|| {
                PyValueError::new_err(format!("max_steps must be a positive int, got {n}"))
            })?;
        }
        o.validate().map_err(env_err)?;
        Ok(o)
    }
}

/// Builds the env of `kind` (`search`, `transit`, `global`) from its options.
pub(crate) fn build(kind: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<AnyEnv> {
    match kind {
        "search" => {
            let o = Opts::new("search", SEARCH_KEYS, kwargs)?;
            let mut cfg = SearchConfig {
                local: o.local()?,
                ..SearchConfig::default()
            };
            if let Some(g) = o.get::<String>("room_gen", "a string")? {
                cfg.room_gen = g.parse::<RoomGen>().map_err(env_err)?;
            }
            if let Some(b) = o.get::<bool>("random_size", "a bool")? {
                cfg.random_size = b;
            }
            if let Some(b) = o.get::<bool>("random_shapes", "a bool")? {
                cfg.random_shapes = b;
            }
            Ok(AnyEnv::Search(Box::new(
                SearchEnv::new(cfg).map_err(env_err)?,
            )))
        }
        "transit" => {
            let o = Opts::new("transit", TRANSIT_KEYS, kwargs)?;
            let cfg = TransitConfig {
                local: o.local()?,
                map_path: o.get::<String>("map_path", "a string")?.map(Into::into),
            };
            Ok(AnyEnv::Transit(Box::new(
                TransitEnv::new(cfg).map_err(env_err)?,
            )))
        }
        "global" => {
            let o = Opts::new("global", GLOBAL_KEYS, kwargs)?;
            let mut cfg = GlobalConfig {
                permute: true,
                ..GlobalConfig::default()
            };
            if let Some(c) = o.get::<String>("cost", "a string")? {
                cfg.cost = c.parse::<MoveCost>().map_err(env_err)?;
            }
            cfg.distance_weight = o.get::<f64>("distance_weight", "a float")?;
            if let Some(n) = o.get::<i64>("max_steps", "an int")? {
                cfg.max_steps =
                    Some(u32::try_from(n).ok().filter(|&n| n > 0).ok_or_else(|| {
                        PyValueError::new_err(format!("max_steps must be a positive int, got {n}"))
                    })?);
            }
            if let Some(b) = o.get::<bool>("permute", "a bool")? {
                cfg.permute = b;
            }
            if let Some(b) = o.get::<bool>("exploring_starts", "a bool")? {
                cfg.exploring_starts = b;
            }
            if let Some(l) = o.get::<String>("location", "a string")? {
                cfg.location = l.parse::<LocationEncoding>().map_err(env_err)?;
            }
            let env = match o.get::<String>("map_path", "a string")? {
                None => GlobalEnv::four_room(cfg),
                Some(p) => {
                    let map = scoutflow_map::load_map(std::path::Path::new(&p))
                        .map_err(|e| PyValueError::new_err(e.to_string()))?;
                    GlobalEnv::from_map(map, cfg)
                }
            }
            .map_err(env_err)?;
            Ok(AnyEnv::Global(Box::new(env)))
        }
        other => Err(PyValueError::new_err(format!(
            "unknown env kind {other:?}; choose search, transit or global"
        ))),
    }
}
