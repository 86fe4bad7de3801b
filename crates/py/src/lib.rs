//! Python binding of the Scoutflow environments (`scoutflow._native`, built by maturin).
//!
//! - `Env(kind, **options)`: one search, transit or global env (`reset`, `step`).
//! - `VecEnv(kind, num_envs, **options)`: a batch stepped by `step_into` into caller-owned
//!   numpy buffers, auto-resetting finished copies.
//! - `render_chart(path, title, x_label, y_label, series)`: a line chart PNG by
//!   `scoutflow-render`.
//! - `bench_native(seconds, num_envs, threads, **options)`: steps per second of the search env
//!   stepped by Rust alone (the native rows of `python -m scoutflow.bench`).
//!
//! Every array is checked for dtype (by pyo3/numpy), contiguity and shape here; bad input raises
//! `TypeError` or `ValueError`, never a panic. The gymnasium classes live in the Python package.

// pyo3's macros expand to code that trips these lints.
#![allow(unsafe_code)]

mod options;

use numpy::{
    PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use scoutflow_env::{AnyEnv, Env, EnvError, StepInfo, VecEnv};
use scoutflow_render::{Chart, Series};

/// An [`EnvError`] as a Python exception: `RuntimeError` for a step without reset, else
/// `ValueError`.
pub(crate) fn env_err(e: EnvError) -> PyErr {
    match e {
        EnvError::NeedsReset => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// The info dict of a step (its keys interned: made once, not on every step).
fn info_dict<'py>(py: Python<'py>, info: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(intern!(py, "steps"), info.steps)?;
    d.set_item(intern!(py, "time_s"), info.time_s)?;
    d.set_item(intern!(py, "new_cells"), info.new_cells)?;
    d.set_item(intern!(py, "collision"), info.collision)?;
    d.set_item(intern!(py, "is_success"), info.success)?;
    d.set_item(intern!(py, "progress"), info.progress)?;
    Ok(d)
}

fn contiguous<'a, T: numpy::Element>(
    what: &str,
    a: &'a PyReadonlyArray1<'_, T>,
) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what} must be a C-contiguous array")))
}

fn shape_err(what: &str, got: &[usize], want: &[usize]) -> PyErr {
    PyValueError::new_err(format!("{what} has shape {got:?}, expected {want:?}"))
}

/// One environment (`kind`: search, transit or global).
#[pyclass(module = "scoutflow._native", name = "Env", unsendable)]
struct PyEnv {
    inner: AnyEnv,
}

#[pymethods]
impl PyEnv {
    #[new]
    #[pyo3(signature = (kind, **options))]
    fn new(kind: &str, options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self {
            inner: options::build(kind, options)?,
        })
    }

    /// `search`, `transit` or `global`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    /// Observation length.
    #[getter]
    fn obs_len(&self) -> usize {
        self.inner.obs_len()
    }

    /// Action length (3 for local envs, 1 for global).
    #[getter]
    fn action_len(&self) -> usize {
        self.inner.action_len()
    }

    /// Number of discrete actions (rooms) of the global env; 0 for the local envs.
    #[getter]
    fn n_actions(&self) -> usize {
        self.inner.discrete_actions()
    }

    /// Starts an episode; returns the first observation (float32).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let obs = self.inner.reset(seed).map_err(env_err)?;
        Ok(PyArray1::from_vec(py, obs))
    }

    /// One step with a float32 action (local: 3 values in [-0.25, 0.25]; global: one room
    /// index), each value first multiplied by `scale` in float32 (the Gymnasium classes pass
    /// `ACTION_SCALE`: the same product numpy's `action * np.float32(scale)` gives, without a
    /// numpy call per step); returns `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (action, scale=1.0))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
        scale: f32,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f32,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let given = contiguous("action", &action)?;
        let n = self.inner.action_len();
        if given.len() != n {
            return Err(shape_err("action", &[given.len()], &[n]));
        }
        // Local envs take 3 values, the global env 1.
        let mut a = [0.0f32; 3];
        let a = &mut a[..n.min(3)];
        for (o, v) in a.iter_mut().zip(given) {
            *o = if scale == 1.0 { *v } else { *v * scale };
        }
        let out = self.inner.step(a).map_err(env_err)?;
        let obs = PyArray1::from_slice(py, self.inner.observation());
        Ok((
            obs,
            out.reward,
            out.terminated,
            out.truncated,
            info_dict(py, &out.info)?,
        ))
    }

    /// Which discrete actions are useful now (global env; all true for local envs).
    fn action_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let mut m = vec![true; self.inner.discrete_actions().max(1)];
        self.inner.action_mask_into(&mut m);
        PyArray1::from_vec(py, m)
    }

    /// Global env: the optimal return of each action now (exact dynamic programming).
    fn q_values(&self) -> PyResult<Vec<f64>> {
        match &self.inner {
            AnyEnv::Global(g) => Ok(g.q_values()),
            _ => Err(PyValueError::new_err(
                "q_values is only defined for the global env",
            )),
        }
    }
}

/// A batch of `num_envs` envs of one kind, stepped at once.
#[pyclass(module = "scoutflow._native", name = "VecEnv", unsendable)]
struct PyVecEnv {
    inner: VecEnv<AnyEnv>,
}

fn check_2d(what: &str, shape: &[usize], want: [usize; 2]) -> PyResult<()> {
    if shape == want {
        Ok(())
    } else {
        Err(shape_err(what, shape, &want))
    }
}

fn check_1d(what: &str, shape: &[usize], n: usize) -> PyResult<()> {
    if shape == [n] {
        Ok(())
    } else {
        Err(shape_err(what, shape, &[n]))
    }
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (kind, num_envs, **options))]
    fn new(kind: &str, num_envs: usize, options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        if !(1..=65_536).contains(&num_envs) {
            return Err(PyValueError::new_err(format!(
                "num_envs must be in 1..=65536, got {num_envs}"
            )));
        }
        let envs = (0..num_envs)
            .map(|_| options::build(kind, options))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self {
            inner: VecEnv::new(envs).map_err(env_err)?,
        })
    }

    /// Number of copies.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Observation length of one copy.
    #[getter]
    fn obs_len(&self) -> usize {
        self.inner.obs_len()
    }

    /// Action length of one copy.
    #[getter]
    fn action_len(&self) -> usize {
        self.inner.action_len()
    }

    /// Discrete actions of one copy (global), 0 for local envs.
    #[getter]
    fn n_actions(&self) -> usize {
        self.inner.discrete_actions()
    }

    /// OS threads `step_into` steps the copies on (1: the caller's thread only). The result
    /// does not depend on it.
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    #[setter]
    fn set_threads(&mut self, threads: usize) -> PyResult<()> {
        if threads == 0 {
            return Err(PyValueError::new_err("threads must be at least 1"));
        }
        self.inner.set_threads(threads);
        Ok(())
    }

    /// Resets every copy (copy i with `seed + i`) into `obs` (float32, `[num_envs, obs_len]`).
    #[pyo3(signature = (obs, seed=None))]
    fn reset_into(
        &mut self,
        mut obs: PyReadwriteArray2<'_, f32>,
        seed: Option<u64>,
    ) -> PyResult<()> {
        check_2d("obs", obs.shape(), [self.inner.len(), self.inner.obs_len()])?;
        let o = obs
            .as_slice_mut()
            .map_err(|_| PyValueError::new_err("obs must be a C-contiguous array"))?;
        self.inner.reset_into(seed, o).map_err(env_err)
    }

    /// Steps every copy: `actions` float32 `[num_envs, action_len]`; writes `obs` float32
    /// `[num_envs, obs_len]`, `rewards` float32, `terminated` and `truncated` bool `[num_envs]`.
    /// Finished copies are reset; their last observation is `final_obs(i)`.
    fn step_into(
        &mut self,
        actions: PyReadonlyArray2<'_, f32>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f32>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        let n = self.inner.len();
        check_2d("actions", actions.shape(), [n, self.inner.action_len()])?;
        check_2d("obs", obs.shape(), [n, self.inner.obs_len()])?;
        check_1d("rewards", rewards.shape(), n)?;
        check_1d("terminated", terminated.shape(), n)?;
        check_1d("truncated", truncated.shape(), n)?;
        let bad = |w: &str| PyValueError::new_err(format!("{w} must be a C-contiguous array"));
        let a = actions.as_slice().map_err(|_| bad("actions"))?;
        let o = obs.as_slice_mut().map_err(|_| bad("obs"))?;
        let r = rewards.as_slice_mut().map_err(|_| bad("rewards"))?;
        let te = terminated.as_slice_mut().map_err(|_| bad("terminated"))?;
        let tr = truncated.as_slice_mut().map_err(|_| bad("truncated"))?;
        self.inner.step_into(a, o, r, te, tr).map_err(env_err)
    }

    /// The last observation of the episode copy `i` finished in the latest step, else None.
    fn final_obs<'py>(&self, py: Python<'py>, i: usize) -> Option<Bound<'py, PyArray1<f32>>> {
        self.inner.final_obs(i).map(|o| PyArray1::from_slice(py, o))
    }

    /// The infos of the latest step, one dict per copy.
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.inner
            .infos()
            .iter()
            .map(|i| info_dict(py, i))
            .collect()
    }

    /// Action masks `[num_envs, n_actions]` (global env).
    fn action_masks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let (n, k) = (self.inner.len(), self.n_actions());
        if k == 0 {
            return Err(PyValueError::new_err(
                "action masks exist for the global env only",
            ));
        }
        let mut m = vec![true; n * k];
        self.inner.action_masks_into(&mut m).map_err(env_err)?;
        let rows: Vec<Vec<bool>> = m.chunks(k).map(<[bool]>::to_vec).collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

/// Writes a line chart PNG at `path`; `series` is a list of `(label, xs, ys)`.
#[pyfunction]
#[pyo3(signature = (path, title, x_label, y_label, series, width=800, height=500))]
fn render_chart(
    path: &str,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: Vec<(String, Vec<f64>, Vec<f64>)>,
    width: u32,
    height: u32,
) -> PyResult<()> {
    let mut out = Vec::with_capacity(series.len());
    for (label, xs, ys) in series {
        if xs.len() != ys.len() {
            return Err(PyValueError::new_err(format!(
                "series {label:?} has {} x values and {} y values",
                xs.len(),
                ys.len()
            )));
        }
        out.push(Series {
            label,
            points: xs.into_iter().zip(ys).map(|(x, y)| [x, y]).collect(),
            dashed: false,
        });
    }
    let chart = Chart {
        title: title.to_string(),
        x_label: x_label.to_string(),
        y_label: y_label.to_string(),
        series: out,
        size_px: (width, height),
    };
    let png =
        scoutflow_render::render_chart(&chart).map_err(|e| PyValueError::new_err(e.to_string()))?;
    std::fs::write(path, png).map_err(|e| PyOSError::new_err(format!("{path}: {e}")))
}

/// Steps per second of the search env (`**options` as for `Env("search", ...)`) stepped by
/// Rust alone for about `seconds`, with the criterion bench's action (0.05, 0, 0.03), finished
/// episodes reset: one env (`num_envs` 0) or a VecEnv of `num_envs` on `threads` threads. The
/// native rows of `python -m scoutflow.bench`, measured in the same run as its Python rows.
#[pyfunction]
#[pyo3(signature = (seconds, num_envs=0, threads=1, **options))]
fn bench_native(
    seconds: f64,
    num_envs: usize,
    threads: usize,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<f64> {
    const ACTION: [f32; 3] = [0.05, 0.0, 0.03];
    let budget = std::time::Duration::from_secs_f64(seconds.clamp(0.01, 600.0));
    let mut steps = 0usize;
    let t = std::time::Instant::now();
    if num_envs == 0 {
        let mut env = options::build("search", options)?;
        let mut obs = vec![0.0; env.obs_len()];
        env.reset_into(Some(1), &mut obs).map_err(env_err)?;
        while t.elapsed() < budget {
            for _ in 0..100 {
                let out = env.step_into(&ACTION, &mut obs).map_err(env_err)?;
                if out.terminated || out.truncated {
                    env.reset_into(None, &mut obs).map_err(env_err)?;
                }
            }
            steps += 100;
        }
    } else {
        let envs = (0..num_envs)
            .map(|_| options::build("search", options))
            .collect::<PyResult<Vec<_>>>()?;
        let mut v = VecEnv::new(envs).map_err(env_err)?.with_threads(threads);
        let n = v.len();
        let mut obs = vec![0.0; n * v.obs_len()];
        v.reset_into(Some(1), &mut obs).map_err(env_err)?;
        let actions: Vec<f32> = (0..n).flat_map(|_| ACTION).collect();
        let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        while t.elapsed() < budget {
            v.step_into(&actions, &mut obs, &mut r, &mut te, &mut tr)
                .map_err(env_err)?;
            steps += n;
        }
    }
    Ok(steps as f64 / t.elapsed().as_secs_f64())
}

/// The native module.
/// Decodes one off-board frame (any Scoutflow message, from any Zenoh key) by its kind byte,
/// with the Rust code every node uses: `(kind, type name, the message as JSON text)`. A frame
/// that is not one (truncated, another version, an unknown kind, trailing bytes, a field out of
/// range) raises `ValueError` saying why.
#[pyfunction]
fn decode_wire(frame: &[u8]) -> PyResult<(u8, &'static str, String)> {
    let m = scoutflow_transport::inspect::decode_any(frame).map_err(|e| {
        pyo3::exceptions::PyValueError::new_err(format!("not a Scoutflow frame: {e}"))
    })?;
    Ok((m.kind, m.name, m.json.to_string()))
}

/// Every kind byte of the wire and its message type's name.
#[pyfunction]
fn wire_kinds() -> Vec<(u8, &'static str)> {
    scoutflow_transport::inspect::KINDS.to_vec()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(decode_wire, m)?)?;
    m.add_function(wrap_pyfunction!(wire_kinds, m)?)?;
    m.add_class::<PyEnv>()?;
    m.add_class::<PyVecEnv>()?;
    m.add_function(wrap_pyfunction!(render_chart, m)?)?;
    m.add_function(wrap_pyfunction!(bench_native, m)?)?;
    m.add("SEARCH_OBS_LEN", 47)?;
    m.add("TRANSIT_OBS_LEN", 48)?;
    Ok(())
}
