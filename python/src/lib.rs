//! `smafmu._native`: the project's co-simulation master (`cosim`) and experiment files
//! (`packaging::experiment`) as a Python extension module. Nothing here simulates: every
//! run is `cosim::Simulation::run`, every metric `cosim::evaluate`, as in `smafmu run`.
//!
//! The GIL is released around loading and running (`Python::detach`). A loaded system
//! (`System`, `Experiment`) keeps its `cosim::Simulation` behind a mutex, so one FMU
//! instance is never called from two threads at once.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use cosim::evaluate::Row;
use cosim::{Literal, Results, RunSpec, Shape, Simulation, StartValue, Stimulus, System};
use numpy::{PyArray1, PyReadonlyArray1};
use packaging::experiment::{self, Experiment as ExpDef, Quantity};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString, PyTuple};

create_exception!(
    _native,
    SimulationError,
    PyRuntimeError,
    "A system could not be loaded or run: an FMU refused a value or a step, a name matched \
     nothing, a file was unreadable. The message is the master's (and the FMU's)."
);

fn value_err(e: impl Into<String>) -> PyErr {
    PyValueError::new_err(e.into())
}

fn sim_err(e: String) -> PyErr {
    SimulationError::new_err(e)
}

// ---------------------------------------------------------------------------------------
// Python values to the master's types

/// A time: a number of seconds, or a string "500 ms" / "2 s".
fn quantity(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Quantity> {
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(Quantity::Text(s.to_str()?.to_owned()));
    }
    v.extract::<f64>().map(Quantity::Number).map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: a number of seconds or a string such as \"500 ms\""
        ))
    })
}

fn sample_of(v: &Bound<'_, PyAny>, ts: f64, what: &str) -> PyResult<usize> {
    experiment::sample(&quantity(v, what)?, ts).map_err(|e| value_err(format!("{what}: {e}")))
}

/// A start value: bool, int (also numpy integers), float, "<number> <unit>", or
/// (number, "unit").
fn start_value(target: &str, v: &Bound<'_, PyAny>) -> PyResult<StartValue> {
    let what = format!("start value {target}");
    if v.is_instance_of::<PyBool>() {
        return Ok(StartValue::new(
            target,
            Literal::Boolean(v.extract()?),
            None,
        ));
    }
    if let Ok(s) = v.cast::<PyString>() {
        let s = s.to_str()?.trim();
        match s {
            "true" => return Ok(StartValue::new(target, Literal::Boolean(true), None)),
            "false" => return Ok(StartValue::new(target, Literal::Boolean(false), None)),
            _ => {}
        }
        let (x, unit) = experiment::split_unit(&Quantity::Text(s.to_owned()))
            .map_err(|e| value_err(format!("{what}: {e}")))?;
        return Ok(StartValue::new(target, Literal::Real(x), unit.as_deref()));
    }
    if let Ok(t) = v.cast::<PyTuple>() {
        // (value, "unit"): a number and its unit, exactly
        let (x, unit): (f64, String) = t
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{what}: a tuple is (number, \"unit\")")))?;
        return Ok(StartValue::new(target, Literal::Real(x), Some(&unit)));
    }
    if v.hasattr("__index__")? {
        let i: i64 = v
            .extract()
            .map_err(|_| value_err(format!("{what}: integer out of range")))?;
        return Ok(StartValue::new(target, Literal::Integer(i), None));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(StartValue::new(target, Literal::Real(x), None));
    }
    Err(PyTypeError::new_err(format!(
        "{what}: a bool, an int, a float or a string \"<number> <unit>\", not {}",
        v.get_type().name()?
    )))
}

fn start_values(d: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<StartValue>> {
    let mut out = Vec::new();
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err("start_values: keys are \"component.variable\" strings")
            })?;
            out.push(start_value(&k, &v)?);
        }
    }
    Ok(out)
}

fn floats(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = v.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(a.as_array().to_vec());
    }
    v.extract::<Vec<f64>>()
        .map_err(|_| PyTypeError::new_err(format!("{what}: a sequence of numbers")))
}

fn get<'py>(d: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?
        .ok_or_else(|| value_err(format!("{what}: needs \"{key}\"")))
}

fn only_keys(d: &Bound<'_, PyDict>, keys: &[&str], what: &str) -> PyResult<()> {
    for k in d.keys() {
        let k: String = k.extract()?;
        if !keys.contains(&k.as_str()) {
            return Err(value_err(format!(
                "{what}: unknown key \"{k}\" (known: {})",
                keys.join(", ")
            )));
        }
    }
    Ok(())
}

/// A stimulus: a bare number (a constant), or a dict with "unit" and one shape of
/// constant, steps, pulses, sinusoid, table, samples. Times are seconds (or "500 ms").
fn stimulus(target: &str, v: &Bound<'_, PyAny>, ts: Option<f64>) -> PyResult<Stimulus> {
    let what = format!("stimulus {target}");
    let Ok(d) = v.cast::<PyDict>() else {
        let x: f64 = v.extract().map_err(|_| {
            PyTypeError::new_err(format!("{what}: a number or a dict with one shape"))
        })?;
        return Ok(Stimulus::new(target, Shape::Constant(x), None));
    };
    const SHAPES: [&str; 6] = [
        "constant", "steps", "pulses", "sinusoid", "table", "samples",
    ];
    let mut keys = SHAPES.to_vec();
    keys.push("unit");
    only_keys(d, &keys, &what)?;
    let given: Vec<&str> = SHAPES
        .iter()
        .copied()
        .filter(|k| d.contains(*k).unwrap_or(false))
        .collect();
    let [shape_key] = given.as_slice() else {
        return Err(value_err(format!(
            "{what}: give exactly one of {}",
            SHAPES.join(", ")
        )));
    };
    let need_ts = || {
        ts.ok_or_else(|| {
            value_err(format!(
                "{what}: the system gives no base step to place times on samples: give step="
            ))
        })
    };
    let body = get(d, shape_key, &what)?;
    let sub = |k: &str| format!("{what}: {shape_key}.{k}");
    let shape = match *shape_key {
        "constant" => Shape::Constant(
            body.extract()
                .map_err(|_| PyTypeError::new_err(sub("value")))?,
        ),
        "steps" => {
            let s = body.cast::<PyDict>().map_err(|_| {
                value_err(format!(
                    "{what}: steps = {{\"levels\": [...], \"every\": seconds}}"
                ))
            })?;
            only_keys(s, &["levels", "every"], &what)?;
            Shape::Steps {
                levels: floats(&get(s, "levels", &what)?, &sub("levels"))?,
                every: sample_of(&get(s, "every", &what)?, need_ts()?, &sub("every"))?,
            }
        }
        "pulses" => {
            let ts = need_ts()?;
            let mut v = Vec::new();
            for p in body.try_iter()? {
                let p = p?;
                let (a, b, x) = if let Ok(pd) = p.cast::<PyDict>() {
                    only_keys(pd, &["from", "to", "value"], &what)?;
                    (
                        get(pd, "from", &what)?,
                        get(pd, "to", &what)?,
                        get(pd, "value", &what)?,
                    )
                } else if let Ok(t) = p.cast::<PyTuple>() {
                    if t.len() != 3 {
                        return Err(value_err(format!("{what}: a pulse is (from, to, value)")));
                    }
                    (t.get_item(0)?, t.get_item(1)?, t.get_item(2)?)
                } else {
                    return Err(value_err(format!(
                        "{what}: a pulse is {{\"from\": s, \"to\": s, \"value\": x}} or (from, to, value)"
                    )));
                };
                v.push((
                    sample_of(&a, ts, &sub("from"))?,
                    sample_of(&b, ts, &sub("to"))?,
                    x.extract()
                        .map_err(|_| PyTypeError::new_err(sub("value")))?,
                ));
            }
            Shape::Pulses(v)
        }
        "sinusoid" => {
            let s = body
                .cast::<PyDict>()
                .map_err(|_| value_err(format!("{what}: sinusoid is a dict")))?;
            only_keys(s, &["amplitude", "offset", "period", "derivative"], &what)?;
            let num = |k: &str| -> PyResult<f64> {
                get(s, k, &what)?
                    .extract()
                    .map_err(|_| PyTypeError::new_err(sub(k)))
            };
            Shape::Sinusoid {
                amplitude: num("amplitude")?,
                offset: num("offset")?,
                period: experiment::finite_seconds(&quantity(
                    &get(s, "period", &what)?,
                    &sub("period"),
                )?)
                .map_err(|e| value_err(format!("{}: {e}", sub("period"))))?,
                derivative: match s.get_item("derivative")? {
                    Some(x) => x
                        .extract()
                        .map_err(|_| PyTypeError::new_err(sub("derivative")))?,
                    None => 0,
                },
            }
        }
        "table" => {
            let ts = need_ts()?;
            let s = body
                .cast::<PyDict>()
                .map_err(|_| value_err(format!("{what}: table is a dict")))?;
            only_keys(s, &["at", "values", "before"], &what)?;
            let mut at = Vec::new();
            for t in get(s, "at", &what)?.try_iter()? {
                at.push(sample_of(&t?, ts, &sub("at"))?);
            }
            Shape::Table {
                at,
                values: floats(&get(s, "values", &what)?, &sub("values"))?,
                before: match s.get_item("before")? {
                    Some(x) => x
                        .extract()
                        .map_err(|_| PyTypeError::new_err(sub("before")))?,
                    None => 0.0,
                },
            }
        }
        _ => Shape::Samples(floats(&body, &sub("samples"))?),
    };
    shape
        .check()
        .map_err(|e| value_err(format!("{what}: {e}")))?;
    let unit = match d.get_item("unit")? {
        Some(u) => Some(
            u.extract::<String>()
                .map_err(|_| PyTypeError::new_err(format!("{what}: unit is a string")))?,
        ),
        None => None,
    };
    Ok(Stimulus::new(target, shape, unit.as_deref()))
}

fn stimuli(d: Option<&Bound<'_, PyDict>>, ts: Option<f64>) -> PyResult<Vec<Stimulus>> {
    let mut out = Vec::new();
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err("stimuli: keys are \"component.variable\" strings")
            })?;
            out.push(stimulus(&k, &v, ts)?);
        }
    }
    Ok(out)
}

fn strings(v: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Vec<String>> {
    match v {
        None => Ok(Vec::new()),
        Some(v) if v.is_instance_of::<PyString>() => Ok(vec![v.extract()?]),
        Some(v) => v
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{what}: a list of strings"))),
    }
}

/// Everything `simulate` takes beyond the system, as Python gave it.
struct Args<'a, 'py> {
    stop_time: Option<f64>,
    step: Option<f64>,
    start_values: Option<&'a Bound<'py, PyDict>>,
    stimuli: Option<&'a Bound<'py, PyDict>>,
    record: Option<&'a Bound<'py, PyAny>>,
    component_steps: Option<&'a Bound<'py, PyDict>>,
}

impl Args<'_, '_> {
    fn spec(&self, base_step: Option<f64>) -> PyResult<RunSpec> {
        if let Some(h) = self.step {
            if !(h.is_finite() && h > 0.0) {
                return Err(value_err(format!("step = {h}: must be finite and > 0")));
            }
        }
        let mut component_steps = Vec::new();
        if let Some(d) = self.component_steps {
            for (k, v) in d.iter() {
                component_steps.push((
                    k.extract::<String>()?,
                    v.extract::<f64>().map_err(|_| {
                        PyTypeError::new_err("component_steps: {\"component pattern\": seconds}")
                    })?,
                ));
            }
        }
        Ok(RunSpec {
            stop_time: self.stop_time,
            step: self.step,
            start_values: start_values(self.start_values)?,
            stimuli: stimuli(self.stimuli, self.step.or(base_step))?,
            record: strings(self.record, "record")?,
            component_steps,
            work: None,
        })
    }
}

// ---------------------------------------------------------------------------------------
// The master's results to Python

fn to_dict<'py>(py: Python<'py>, r: Results, with_info: bool) -> PyResult<Bound<'py, PyAny>> {
    let data = PyDict::new(py);
    let info = PyDict::new(py);
    if with_info {
        let units = PyDict::new(py);
        for (n, (u, d)) in r.names.iter().zip(&r.units) {
            units.set_item(n, (u.clone(), d.clone()))?;
        }
        info.set_item("units", units)?;
        info.set_item("warnings", r.warnings.clone())?;
        let comps = PyList::empty(py);
        for c in &r.components {
            let d = PyDict::new(py);
            d.set_item("name", &c.name)?;
            d.set_item("model", &c.model)?;
            d.set_item("guid", &c.guid)?;
            d.set_item("step", c.step)?;
            comps.append(d)?;
        }
        info.set_item("components", comps)?;
        info.set_item("base_step", r.base_step)?;
    }
    for (n, c) in r.names.into_iter().zip(r.cols) {
        data.set_item(n, PyArray1::from_vec(py, c))?;
    }
    if with_info {
        Ok(PyTuple::new(py, [data.into_any(), info.into_any()])?.into_any())
    } else {
        Ok(data.into_any())
    }
}

fn rows_to_py<'py>(py: Python<'py>, label: &str, rows: &[Row]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for r in rows {
        let d = PyDict::new(py);
        d.set_item("run", label)?;
        d.set_item("name", &r.name)?;
        d.set_item("unit", &r.unit)?;
        d.set_item("value", r.value)?;
        d.set_item("informative", r.informative)?;
        out.append(d)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------
// A loaded system

/// A `Simulation` that owns its system, moved between threads whole.
struct Loaded(Simulation<'static>);

// SAFETY: `Simulation` is !Send only because of the `Rc`s that share each loaded FMU
// library and variable table among its own components. Every one of those `Rc`s (and the
// `RefCell` message logs the FMUs write into) lives inside this one value; none is ever
// handed out (runs return owned `Results`). Moving the whole value to another thread
// therefore moves every reference count with it, and the `Mutex` that holds a `Loaded`
// makes sure that only one thread at a time touches it, and so any FMU instance in it.
unsafe impl Send for Loaded {}

/// A system file loaded once: its FMUs unpacked, their libraries loaded, their instances
/// made; each run resets them (bit for bit a fresh run). After a failed run the
/// instances are thrown away and made anew at the next, so a failure never leaks into
/// another run.
struct Engine {
    path: PathBuf,
    work: Option<PathBuf>,
    inner: Mutex<Option<Loaded>>,
}

fn load(path: &Path, work: Option<&Path>) -> Result<Loaded, String> {
    let sys = System::load_in(path, work)?;
    Ok(Loaded(Simulation::owned(sys, work)?))
}

impl Engine {
    fn new(path: PathBuf, work: Option<PathBuf>) -> Result<(Engine, SystemInfo), String> {
        let loaded = load(&path, work.as_deref())?;
        let info = SystemInfo::of(loaded.0.system());
        Ok((
            Engine {
                path,
                work,
                inner: Mutex::new(Some(loaded)),
            },
            info,
        ))
    }

    /// One run (call without the GIL).
    fn run(&self, spec: &RunSpec) -> Result<Results, String> {
        let mut guard = self.inner.lock().unwrap_or_else(|p| {
            // a panic inside a run: do not trust the instances
            let mut g = p.into_inner();
            *g = None;
            g
        });
        if guard.is_none() {
            *guard = Some(load(&self.path, self.work.as_deref())?);
        }
        let r = guard
            .as_mut()
            .map(|l| l.0.run(spec))
            .unwrap_or_else(|| Err("not loaded".into()));
        if r.is_err() {
            *guard = None;
        }
        r
    }

    /// With the loaded system.
    fn with<T>(&self, f: impl FnOnce(&System) -> Result<T, String>) -> Result<T, String> {
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        if guard.is_none() {
            *guard = Some(load(&self.path, self.work.as_deref())?);
        }
        match guard.as_ref() {
            Some(l) => f(l.0.system()),
            None => Err("not loaded".into()),
        }
    }
}

#[derive(Clone)]
struct SystemInfo {
    name: String,
    components: Vec<String>,
    base_step: Option<f64>,
    start_time: f64,
    stop_time: Option<f64>,
}

impl SystemInfo {
    fn of(s: &System) -> SystemInfo {
        SystemInfo {
            name: s.name.clone(),
            components: s.components.iter().map(|c| c.name.clone()).collect(),
            base_step: s.base_step,
            start_time: s.start_time,
            stop_time: s.stop_time,
        }
    }
}

fn path_of(v: &Bound<'_, PyAny>) -> PyResult<PathBuf> {
    v.extract::<PathBuf>()
        .map_err(|_| PyTypeError::new_err("a path (str or os.PathLike)"))
}

/// A system (.ssp archive, folder with SystemStructure.ssd, .ssd file, or one .fmu) loaded once
/// for many runs: `System(path).simulate(stop_time, ...)`.
#[pyclass(module = "smafmu._native", name = "System", frozen)]
struct PySystem {
    engine: Engine,
    info: SystemInfo,
}

#[pymethods]
impl PySystem {
    #[new]
    #[pyo3(signature = (path, *, work = None))]
    fn new(py: Python<'_>, path: &Bound<'_, PyAny>, work: Option<PathBuf>) -> PyResult<Self> {
        let path = path_of(path)?;
        let (engine, info) = py.detach(|| Engine::new(path, work)).map_err(sim_err)?;
        Ok(PySystem { engine, info })
    }

    /// Run the loaded system once (every run starts from the FMUs' start values: bit for
    /// bit a fresh run) and return its recording.
    ///
    /// ``System(path).simulate(stop_time=None, *, step=None, start_values=None,
    /// stimuli=None, record=None, component_steps=None, with_info=False)``: the arguments of
    /// ``smafmu.simulate`` but the system (see ``help(smafmu.simulate)`` for each one):
    /// ``stop_time`` and ``step`` in s; ``start_values`` ``{"component.variable": value}``
    /// in the variable's SI unit (K, rad: a bare ``22`` for ``plant.Ta`` would be 22 K and is
    /// refused, below the FMU's 173.15 K minimum, with a hint) or as
    /// ``"24 degC"`` / ``(24, "degC")``, Booleans as ``True``/``False`` or ``1``/``0``;
    /// ``stimuli`` ``{"component.input": number or shape dict}``; ``record`` patterns;
    /// ``component_steps`` ``{"component": s}``. Returns ``{"time": array, "c.v": array}``
    /// in SI units (with ``with_info``: ``(recording, info)``); raises SimulationError with
    /// the master's or the FMU's message.
    ///
    /// Example::
    ///
    ///     s = smafmu.System("dist/SmaFingerLoop.ssp")
    ///     r = s.simulate(10.0, start_values={"plant.Ta": "30 degC"}, record="plant.theta")
    ///     r["plant.theta"][-1]  # rad
    #[pyo3(signature = (stop_time = None, *, step = None, start_values = None, stimuli = None, record = None, component_steps = None, with_info = false))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        stop_time: Option<f64>,
        step: Option<f64>,
        start_values: Option<&Bound<'py, PyDict>>,
        stimuli: Option<&Bound<'py, PyDict>>,
        record: Option<&Bound<'py, PyAny>>,
        component_steps: Option<&Bound<'py, PyDict>>,
        with_info: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let args = Args {
            stop_time,
            step,
            start_values,
            stimuli,
            record,
            component_steps,
        };
        let spec = args.spec(self.info.base_step)?;
        let r = py.detach(|| self.engine.run(&spec)).map_err(sim_err)?;
        to_dict(py, r, with_info)
    }

    /// The system's name (its SSD's system name).
    #[getter]
    fn name(&self) -> String {
        self.info.name.clone()
    }
    #[getter]
    fn components(&self) -> Vec<String> {
        self.info.components.clone()
    }
    #[getter]
    fn base_step(&self) -> Option<f64> {
        self.info.base_step
    }
    #[getter]
    fn start_time(&self) -> f64 {
        self.info.start_time
    }
    #[getter]
    fn stop_time(&self) -> Option<f64> {
        self.info.stop_time
    }
    #[getter]
    fn path(&self) -> PathBuf {
        self.engine.path.clone()
    }

    /// The names of the components whose FMU has this model name.
    fn components_of(&self, py: Python<'_>, model: &str) -> PyResult<Vec<String>> {
        py.detach(|| self.engine.with(|s| s.components_of(model)))
            .map_err(sim_err)
    }

    fn __repr__(&self) -> String {
        format!(
            "smafmu.System({:?}: {} components)",
            self.engine.path.display().to_string(),
            self.info.components.len()
        )
    }
}

/// Run a system once: `system` is a path (loaded for this run) or a `System`.
#[pyfunction]
#[pyo3(signature = (system, stop_time = None, *, step = None, start_values = None, stimuli = None, record = None, component_steps = None, with_info = false))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    system: &Bound<'py, PyAny>,
    stop_time: Option<f64>,
    step: Option<f64>,
    start_values: Option<&Bound<'py, PyDict>>,
    stimuli: Option<&Bound<'py, PyDict>>,
    record: Option<&Bound<'py, PyAny>>,
    component_steps: Option<&Bound<'py, PyDict>>,
    with_info: bool,
) -> PyResult<Bound<'py, PyAny>> {
    if let Ok(s) = system.cast::<PySystem>() {
        return s.get().simulate(
            py,
            stop_time,
            step,
            start_values,
            stimuli,
            record,
            component_steps,
            with_info,
        );
    }
    let path = path_of(system)?;
    let sys = py.detach(|| System::load(&path)).map_err(sim_err)?;
    let args = Args {
        stop_time,
        step,
        start_values,
        stimuli,
        record,
        component_steps,
    };
    let spec = args.spec(sys.base_step)?;
    let r = py
        .detach(|| cosim::simulate(&sys, &spec))
        .map_err(sim_err)?;
    to_dict(py, r, with_info)
}

// ---------------------------------------------------------------------------------------
// Experiment files

/// An experiment file (`smafmu run`'s format) with its system loaded once: its runs
/// (controllers or variants) repeated with extra start values, returning its metric rows.
#[pyclass(module = "smafmu._native", name = "Experiment", frozen)]
struct PyExperiment {
    exp: ExpDef,
    engine: Engine,
    starts: Vec<Vec<StartValue>>,
    base_step: Option<f64>,
}

impl PyExperiment {
    fn run_index(&self, controller: Option<&str>) -> PyResult<usize> {
        let labels: Vec<&str> = self.exp.runs.iter().map(|r| r.0.as_str()).collect();
        match controller {
            None if labels.len() == 1 => Ok(0),
            None => Err(value_err(format!(
                "{}: name the run (controller=) of {}",
                self.exp.path.display(),
                labels.join(", ")
            ))),
            Some(c) => labels.iter().position(|l| *l == c).ok_or_else(|| {
                value_err(format!(
                    "{}: no run \"{c}\" (runs: {})",
                    self.exp.path.display(),
                    labels.join(", ")
                ))
            }),
        }
    }

    fn run_one(
        &self,
        py: Python<'_>,
        run: usize,
        extra: &[StartValue],
        extra_stimuli: &[Stimulus],
        record: &[String],
    ) -> Result<(Results, Vec<Row>), String> {
        let mut spec = packaging::runner::trial_spec(&self.exp, &self.starts[run], extra);
        spec.stimuli.extend_from_slice(extra_stimuli);
        spec.record.extend_from_slice(record);
        py.detach(|| {
            let label = &self.exp.runs[run].0;
            let r = self
                .engine
                .run(&spec)
                .map_err(|e| format!("{} ({label}): {e}", self.exp.path.display()))?;
            let rows = packaging::runner::metric_rows(&self.exp, &r)?;
            Ok((r, rows))
        })
    }
}

#[pymethods]
impl PyExperiment {
    #[new]
    #[pyo3(signature = (path, *, dist = None, system = None, work = None))]
    fn new(
        py: Python<'_>,
        path: &Bound<'_, PyAny>,
        dist: Option<PathBuf>,
        system: Option<PathBuf>,
        work: Option<PathBuf>,
    ) -> PyResult<Self> {
        let path = path_of(path)?;
        let dist = dist.unwrap_or_else(|| PathBuf::from("dist"));
        py.detach(|| -> Result<PyExperiment, String> {
            let exp = ExpDef::load_with_system(&path, &dist, system.as_deref())?;
            if exp.observers.is_some() {
                return Err(format!(
                    "{}: an observers experiment computes its own metrics; run it with smafmu run",
                    path.display()
                ));
            }
            let (engine, info) = Engine::new(exp.system.clone(), work)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            let starts = engine.with(|s| packaging::runner::run_starts(s, &exp))?;
            Ok(PyExperiment {
                exp,
                engine,
                starts,
                base_step: info.base_step,
            })
        })
        .map_err(sim_err)
    }

    /// One run (`controller`: its label, e.g. "ANFTSMC"; may be left out if the file has
    /// one run) with `start_values` (and `stimuli`) added after the file's own; returns
    /// the metric rows, and with `with_results` also the recording.
    #[pyo3(signature = (controller = None, *, start_values = None, stimuli = None, record = None, with_results = false))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        controller: Option<&str>,
        start_values: Option<&Bound<'py, PyDict>>,
        stimuli: Option<&Bound<'py, PyDict>>,
        record: Option<&Bound<'py, PyAny>>,
        with_results: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let i = self.run_index(controller)?;
        let extra = self::start_values(start_values)?;
        let stims = self::stimuli(stimuli, self.exp.step.or(self.base_step))?;
        let record = strings(record, "record")?;
        let (r, rows) = self
            .run_one(py, i, &extra, &stims, &record)
            .map_err(sim_err)?;
        let rows = rows_to_py(py, &self.exp.runs[i].0, &rows)?;
        if with_results {
            let data = to_dict(py, r, false)?;
            Ok(PyTuple::new(py, [rows.into_any(), data])?.into_any())
        } else {
            Ok(rows.into_any())
        }
    }

    #[getter]
    fn id(&self) -> String {
        self.exp.id.clone()
    }
    #[getter]
    fn title(&self) -> String {
        self.exp.title.clone()
    }
    #[getter]
    fn path(&self) -> PathBuf {
        self.exp.path.clone()
    }
    #[getter]
    fn system(&self) -> PathBuf {
        self.exp.system.clone()
    }
    #[getter]
    fn duration(&self) -> f64 {
        self.exp.duration
    }
    /// The labels of its runs (the controllers, or the variants).
    #[getter]
    fn runs(&self) -> Vec<String> {
        self.exp.runs.iter().map(|r| r.0.clone()).collect()
    }
    /// The names of its metrics (each gives one or more rows).
    #[getter]
    fn metrics(&self) -> Vec<String> {
        self.exp.metrics.iter().map(|m| m.name.clone()).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "smafmu.Experiment({:?}: {} runs, {} metrics)",
            self.exp.path.display().to_string(),
            self.exp.runs.len(),
            self.exp.metrics.len()
        )
    }
}

/// Run an experiment file's runs (all, or the one `controller` names) with extra start
/// values; returns its metric rows, each with the run's label under "run".
#[pyfunction]
#[pyo3(signature = (path, *, start_values = None, controller = None, stimuli = None, dist = None))]
fn run_experiment<'py>(
    py: Python<'py>,
    path: &Bound<'py, PyAny>,
    start_values: Option<&Bound<'py, PyDict>>,
    controller: Option<&str>,
    stimuli: Option<&Bound<'py, PyDict>>,
    dist: Option<PathBuf>,
) -> PyResult<Bound<'py, PyList>> {
    let e = PyExperiment::new(py, path, dist, None, None)?;
    let runs: Vec<usize> = match controller {
        Some(c) => vec![e.run_index(Some(c))?],
        None => (0..e.exp.runs.len()).collect(),
    };
    let extra = self::start_values(start_values)?;
    let stims = self::stimuli(stimuli, e.exp.step.or(e.base_step))?;
    let out = PyList::empty(py);
    for i in runs {
        let (_, rows) = e.run_one(py, i, &extra, &stims, &[]).map_err(sim_err)?;
        for r in rows_to_py(py, &e.exp.runs[i].0, &rows)?.iter() {
            out.append(r)?;
        }
    }
    Ok(out)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySystem>()?;
    m.add_class::<PyExperiment>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(run_experiment, m)?)?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
