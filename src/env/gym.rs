//! Any Gymnasium environment, MuJoCo included, through an embedded Python interpreter.
//!
//! [`GymEnv`] implements [`Env`] by calling Python's `gymnasium` through [pyo3]: `make` is
//! `gymnasium.make(id)`, `reset` is `env.reset(seed=...)` and `step` is `env.step(action)`,
//! Gymnasium's 5-tuple minus `info`. Time limits come from Gymnasium's own `TimeLimit` wrapper
//! (`gymnasium.make` adds it, with `max_episode_steps` from the id's registration), so
//! `truncated` means exactly what it means in Python. Only `Box` and `Discrete` spaces are
//! supported; an environment with another space is refused with a message naming it.
//!
//! # Which Python
//!
//! pyo3 links the tutor against the libpython of the Python it was built with (`PYO3_PYTHON`,
//! else the active virtualenv, else `python3` on `PATH`); `build.rs` records that interpreter
//! and makes the binary load that very libpython. At run time the interpreter starts from
//! that installation's standard library and takes its packages from the first of:
//!
//! 1. the active virtualenv (`VIRTUAL_ENV`), if it is the same Python version;
//! 2. the project's own `.venv` at the workspace root (made by `scripts/setup-python.sh`);
//! 3. the Python the tutor was built with (which may itself be a virtualenv);
//! 4. `python3` on `PATH`.
//!
//! The choice works the way `python` itself does it: the chosen interpreter's path becomes
//! Python's `program_name`, so a virtualenv's `pyvenv.cfg` is honoured exactly as when you
//! run that virtualenv's `python`. `spinup-tutor doctor` shows what was picked.
//!
//! # Keeping the terminal clean
//!
//! Nothing from Python reaches the terminal unless the learner runs with `--verbose`
//! ([`set_verbose`]): Python warnings, `logging` output and prints are kept in a small buffer
//! ([`take_messages`]); MuJoCo's warnings, which it would otherwise print to stderr and append
//! to `MUJOCO_LOG.TXT` in the working directory, go to the same buffer. Errors are reported in
//! one line (`ExceptionType: message`); `--verbose` adds the Python traceback.
//!
//! The Python half of the bridge is `gym_bridge.py`, next to this file.

use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

use pyo3::buffer::{PyBuffer, PyUntypedBuffer};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use pyo3::{ffi, intern, IntoPyObjectExt};

use super::native::grid::{Outcome, TabularModel};
use super::{native, Action, Env, EnvError, EnvResult, Space, Step};

// ---------------------------------------------------------------------------------------------
// Facts recorded by build.rs about the Python the tutor was built against.

const BUILD_PYTHON: &str = env!("SPINUP_BUILD_PYTHON");
/// `major.minor` of the linked libpython.
const BUILD_VERSION: &str = env!("SPINUP_BUILD_PYTHON_VERSION");
const BUILD_FULL_VERSION: &str = env!("SPINUP_BUILD_PYTHON_FULL_VERSION");
/// `sys.base_prefix` of the build interpreter: where its standard library lives.
const BUILD_BASE_PREFIX: &str = env!("SPINUP_BUILD_PYTHON_BASE_PREFIX");
const BUILD_LIBDIR: &str = env!("SPINUP_BUILD_PYTHON_LIBDIR");
const BUILD_SHARED: &str = env!("SPINUP_BUILD_PYTHON_SHARED");
const WORKSPACE_DIR: &str = env!("SPINUP_BUILD_WORKSPACE_DIR");

const BRIDGE_SOURCE: &str = include_str!("gym_bridge.py");

static VERBOSE: AtomicBool = AtomicBool::new(false);

/// Show Python tracebacks, warnings and prints (the CLI's `--verbose`). Off by default.
pub fn set_verbose(verbose: bool) {
    VERBOSE.store(verbose, Ordering::Relaxed);
    // If Python is already running, tell the bridge too.
    if let Some(Ok(bridge)) = BRIDGE.get() {
        Python::attach(|py| {
            let _ = bridge
                .bind(py)
                .call_method1(intern!(py, "set_verbose"), (verbose,));
        });
    }
}

fn verbose() -> bool {
    VERBOSE.load(Ordering::Relaxed)
}

// ---------------------------------------------------------------------------------------------
// Finding and starting Python.

/// The Python installation the bridge runs, as chosen by [`python_choice`].
#[derive(Clone, Debug)]
pub struct PythonChoice {
    /// The interpreter whose packages are used: a virtualenv's `python` or a plain install's.
    pub python: PathBuf,
    /// Why this one, e.g. "the active virtualenv (VIRTUAL_ENV)".
    pub source: String,
    /// Candidates that were passed over, and why.
    pub notes: Vec<String>,
    /// The virtualenv's directory, when the choice is one.
    pub venv: Option<PathBuf>,
}

impl PythonChoice {
    /// The command that installs `package` for this Python.
    pub fn pip_install(&self, package: &str) -> String {
        format!("{} -m pip install {package}", self.python.display())
    }
}

/// Which Python the bridge uses (see the module documentation for the order).
pub fn python_choice() -> &'static PythonChoice {
    static CHOICE: OnceLock<PythonChoice> = OnceLock::new();
    CHOICE.get_or_init(choose_python)
}

fn choose_python() -> PythonChoice {
    let mut notes = Vec::new();
    let mut venvs = Vec::new();
    if let Some(dir) = std::env::var_os("VIRTUAL_ENV").filter(|dir| !dir.is_empty()) {
        venvs.push((PathBuf::from(dir), "the active virtualenv (VIRTUAL_ENV)"));
    }
    if !WORKSPACE_DIR.is_empty() {
        venvs.push((
            Path::new(WORKSPACE_DIR).join(".venv"),
            "the project's .venv",
        ));
    }
    for (dir, source) in venvs {
        if !dir.join("pyvenv.cfg").is_file() {
            if source.contains("VIRTUAL_ENV") {
                notes.push(format!("{}: no pyvenv.cfg, ignored", dir.display()));
            }
            continue;
        }
        match venv_python(&dir) {
            Ok(python) => {
                return PythonChoice {
                    python,
                    source: format!("{source} at {}", dir.display()),
                    notes,
                    venv: Some(dir),
                }
            }
            Err(why) => notes.push(format!("{source} at {}: {why}", dir.display())),
        }
    }
    if !BUILD_PYTHON.is_empty() && Path::new(BUILD_PYTHON).exists() {
        return PythonChoice {
            python: PathBuf::from(BUILD_PYTHON),
            source: "the Python the tutor was built with".to_string(),
            notes,
            venv: None,
        };
    }
    if let Some(python) = find_on_path("python3") {
        notes.push(format!("{BUILD_PYTHON} (used for the build) is gone"));
        return PythonChoice {
            python,
            source: "python3 on PATH".to_string(),
            notes,
            venv: None,
        };
    }
    PythonChoice {
        python: PathBuf::from(if BUILD_PYTHON.is_empty() {
            "python3"
        } else {
            BUILD_PYTHON
        }),
        source: "the Python the tutor was built with (not found)".to_string(),
        notes,
        venv: None,
    }
}

/// The `python` of the virtualenv at `dir`, if it is the Python version the tutor links.
fn venv_python(dir: &Path) -> Result<PathBuf, String> {
    let config = std::fs::read_to_string(dir.join("pyvenv.cfg")).map_err(|e| e.to_string())?;
    // `version` (venv) or `version_info` (virtualenv, uv), e.g. "3.11.7".
    let version = config
        .lines()
        .filter_map(|line| line.split_once('='))
        .find(|(key, _)| matches!(key.trim(), "version" | "version_info"))
        .map(|(_, value)| value.trim().to_string())
        .unwrap_or_default();
    let same_minor = version == BUILD_VERSION || version.starts_with(&format!("{BUILD_VERSION}."));
    if !same_minor {
        return Err(format!(
            "it is Python {version}, the tutor was built with Python {BUILD_VERSION}; ignored"
        ));
    }
    ["python3", "python"]
        .iter()
        .map(|name| dir.join("bin").join(name))
        .find(|path| path.exists())
        .ok_or_else(|| "it has no bin/python3; ignored".to_string())
}

fn find_on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|candidate| candidate.is_file())
}

/// The bridge module (`gym_bridge.py`), loaded once; `Err` says why Python is unusable.
static BRIDGE: OnceLock<Result<Py<PyModule>, String>> = OnceLock::new();

fn bridge() -> Result<&'static Py<PyModule>, String> {
    BRIDGE
        .get_or_init(|| {
            start_python()?;
            Python::attach(|py| {
                load_bridge(py).map_err(|err| {
                    format!(
                        "Python {BUILD_VERSION} started, but the tutor's bridge module failed: {}",
                        describe_error(py, &err, None)
                    )
                })
            })
        })
        .as_ref()
        .map_err(Clone::clone)
}

fn load_bridge(py: Python<'_>) -> PyResult<Py<PyModule>> {
    let source = CString::new(BRIDGE_SOURCE)?;
    let module = PyModule::from_code(
        py,
        &source,
        c"spinup/src/env/gym_bridge.py",
        c"spinup_gym_bridge",
    )?;
    module.call_method1("setup", (verbose(),))?;
    Ok(module.unbind())
}

/// Start the embedded interpreter, configured as described in the module docs.
///
/// This is the one place with `unsafe` code: pyo3's own `Python::initialize` cannot say which
/// installation to use, so we fill in a `PyConfig` ourselves (Python's documented embedding
/// API, see "Python Initialization Configuration" in the CPython docs).
fn start_python() -> Result<(), String> {
    // SAFETY: Py_IsInitialized may be called at any time.
    if unsafe { ffi::Py_IsInitialized() } != 0 {
        return Ok(());
    }
    let choice = python_choice();
    let home = if std::env::var_os("PYTHONHOME").is_some() || BUILD_BASE_PREFIX.is_empty() {
        None
    } else {
        let stdlib = Path::new(BUILD_BASE_PREFIX)
            .join("lib")
            .join(format!("python{BUILD_VERSION}"));
        if !stdlib.join("os.py").exists() {
            return Err(format!(
                "no Python: the tutor was built against Python {BUILD_VERSION} at {BUILD_BASE_PREFIX}, \
                 whose standard library ({}) is gone. Reinstall that Python, or rebuild the tutor \
                 (`cargo build --release`) with the Python you have.",
                stdlib.display()
            ));
        }
        Some(BUILD_BASE_PREFIX)
    };
    let program = CString::new(choice.python.as_os_str().as_encoded_bytes())
        .map_err(|_| "the Python path contains a NUL byte".to_string())?;
    let home = home
        .map(CString::new)
        .transpose()
        .map_err(|_| "the Python prefix contains a NUL byte".to_string())?;

    // SAFETY: the PyConfig is initialised by PyConfig_InitPythonConfig before use and cleared
    // after; the strings are copied by PyConfig_SetBytesString; initialisation happens once,
    // before any other Python call (guarded by BRIDGE's OnceLock).
    unsafe {
        let mut config = std::mem::MaybeUninit::<ffi::PyConfig>::uninit();
        ffi::PyConfig_InitPythonConfig(config.as_mut_ptr());
        let config = config.as_mut_ptr();
        // Like pyo3: the host program, not Python, handles Ctrl-C.
        (*config).install_signal_handlers = 0;
        let mut status =
            ffi::PyConfig_SetBytesString(config, &raw mut (*config).program_name, program.as_ptr());
        if let (false, Some(home)) = (status_failed(status), &home) {
            status = ffi::PyConfig_SetBytesString(config, &raw mut (*config).home, home.as_ptr());
        }
        if !status_failed(status) {
            status = ffi::Py_InitializeFromConfig(config);
        }
        ffi::PyConfig_Clear(config);
        if status_failed(status) {
            let why = if status.err_msg.is_null() {
                "unknown error".to_string()
            } else {
                CStr::from_ptr(status.err_msg)
                    .to_string_lossy()
                    .into_owned()
            };
            return Err(format!(
                "no Python: Python {BUILD_VERSION} could not start ({why}). Check `spinup-tutor doctor`."
            ));
        }
        // Initialisation leaves this thread holding the GIL; release it so any thread can
        // attach with `Python::attach`.
        ffi::PyEval_SaveThread();
    }
    Ok(())
}

fn status_failed(status: ffi::PyStatus) -> bool {
    // SAFETY: PyStatus_Exception only reads the struct.
    unsafe { ffi::PyStatus_Exception(status) != 0 }
}

// ---------------------------------------------------------------------------------------------
// Errors.

/// `ExceptionType: message`, plus the traceback with `--verbose`.
fn describe_error(py: Python<'_>, err: &PyErr, bridge: Option<&Bound<'_, PyModule>>) -> String {
    let type_name = err
        .get_type(py)
        .name()
        .map(|name| name.to_string())
        .unwrap_or_else(|_| "Exception".to_string());
    let mut text = format!("{type_name}: {}", err.value(py));
    if verbose() {
        if let Some(bridge) = bridge {
            let traceback = bridge
                .call_method1(
                    intern!(py, "format_exception"),
                    (err.value(py), err.traceback(py)),
                )
                .and_then(|tb| tb.extract::<String>());
            if let Ok(traceback) = traceback {
                text = format!("{text}\n{traceback}");
            }
        }
    } else {
        text.push_str(" (run with --verbose for the Python traceback)");
    }
    text
}

/// What can go wrong inside a Python call: a Python exception, or our own error.
enum Failure {
    Python(PyErr),
    Env(EnvError),
}

impl From<PyErr> for Failure {
    fn from(err: PyErr) -> Self {
        Failure::Python(err)
    }
}

impl From<EnvError> for Failure {
    fn from(err: EnvError) -> Self {
        Failure::Env(err)
    }
}

impl<'py> From<pyo3::CastIntoError<'py>> for Failure {
    fn from(err: pyo3::CastIntoError<'py>) -> Self {
        Failure::Python(err.into())
    }
}

/// Run `f` attached to Python; a Python exception becomes "Gymnasium failed while {doing} {id}".
fn with_python<T>(
    doing: &str,
    id: &str,
    f: impl for<'py> FnOnce(Python<'py>, &Bound<'py, PyModule>) -> Result<T, Failure>,
) -> EnvResult<T> {
    let bridge = bridge().map_err(EnvError::Backend)?;
    Python::attach(|py| {
        let bridge = bridge.bind(py);
        f(py, bridge).map_err(|failure| match failure {
            Failure::Env(err) => err,
            Failure::Python(err) => EnvError::Backend(format!(
                "Gymnasium failed while {doing} {id}: {}",
                describe_error(py, &err, Some(bridge))
            )),
        })
    })
}

/// Whether the bridge can run Gymnasium environments: `Err` is the message to show,
/// with the command that fixes it.
pub fn available() -> Result<(), String> {
    let status = python_status()?;
    match status.gymnasium {
        Ok(_) => Ok(()),
        Err(why) => Err(no_gymnasium_message(&why)),
    }
}

/// Whether Gymnasium can be used now, asked afresh rather than answered from the status
/// [`python_status`] keeps: `Ok(whether MuJoCo works too)`, or why not. The TUI asks again when
/// a screen that needs it opens, since the learner may have installed it meanwhile.
pub fn recheck() -> Result<bool, String> {
    let status = probe_python()?;
    status.gymnasium.map_err(|why| no_gymnasium_message(&why))?;
    Ok(status.mujoco.is_ok())
}

/// Like [`available`], for MuJoCo environments (HalfCheetah-v5, ...).
pub fn mujoco_available() -> Result<(), String> {
    available()?;
    match python_status()?.mujoco {
        Ok(_) => Ok(()),
        Err(_) => Err(no_mujoco_message()),
    }
}

fn no_gymnasium_message(why: &str) -> String {
    let choice = python_choice();
    let problem = if why == "not installed" {
        String::new()
    } else {
        format!(" (importing it failed: {why})")
    };
    format!(
        "Gymnasium is not installed for the Python the tutor uses{problem}: {}, {}.\n\
         Install it with:  {}\n\
         (or run `scripts/setup-python.sh` to make the project's .venv with Gymnasium and MuJoCo)",
        choice.python.display(),
        choice.source,
        choice.pip_install("gymnasium"),
    )
}

fn no_mujoco_message() -> String {
    let choice = python_choice();
    format!(
        "MuJoCo environments need the `mujoco` package, which the Python the tutor uses ({}) \
         does not have.\nInstall it with:  {}",
        choice.python.display(),
        choice.pip_install("\"gymnasium[mujoco]\""),
    )
}

/// Python warnings, prints and MuJoCo messages kept out of the terminal since the last call,
/// oldest first (empty if Python never started).
pub fn take_messages() -> Vec<String> {
    let Some(Ok(bridge)) = BRIDGE.get() else {
        return Vec::new();
    };
    Python::attach(|py| {
        bridge
            .bind(py)
            .call_method0(intern!(py, "take_messages"))
            .and_then(|messages| messages.extract())
            .unwrap_or_default()
    })
}

/// What `spinup-tutor doctor` reports about Python.
#[derive(Clone, Debug)]
pub struct PythonStatus {
    pub choice: PythonChoice,
    /// `sys.version` of the running interpreter, e.g. "3.11.7".
    pub version: String,
    /// `sys.prefix`: the virtualenv or installation the packages come from.
    pub prefix: String,
    /// Where the linked libpython lives, and whether it is shared ("shared" / "static").
    pub libpython: String,
    /// `Ok(version)` or `Err(why not)`.
    pub gymnasium: Result<String, String>,
    pub mujoco: Result<String, String>,
}

/// Start Python (once) and report on it. `Err` when Python cannot start at all.
pub fn python_status() -> Result<PythonStatus, String> {
    static STATUS: OnceLock<Result<PythonStatus, String>> = OnceLock::new();
    STATUS.get_or_init(probe_python).clone()
}

fn probe_python() -> Result<PythonStatus, String> {
    let bridge = bridge()?;
    Python::attach(|py| {
        // (version, executable, prefix, gymnasium version, why not, mujoco version, why not)
        type Facts = (
            String,
            String,
            String,
            Option<String>,
            Option<String>,
            Option<String>,
            Option<String>,
        );
        let facts: Facts = bridge
            .bind(py)
            .call_method1(intern!(py, "probe"), (true,))
            .and_then(|facts| facts.extract())
            .map_err(|err| describe_error(py, &err, Some(bridge.bind(py))))?;
        let (version, _executable, prefix, gym, gym_err, mj, mj_err) = facts;
        let either = |version: Option<String>, why: Option<String>| {
            version.ok_or_else(|| why.unwrap_or_else(|| "not installed".to_string()))
        };
        let linkage = if BUILD_SHARED == "1" {
            "shared"
        } else {
            "static"
        };
        Ok(PythonStatus {
            choice: python_choice().clone(),
            version,
            prefix,
            libpython: format!(
                "{linkage}, built against Python {BUILD_FULL_VERSION} in {BUILD_LIBDIR}"
            ),
            gymnasium: either(gym, gym_err),
            mujoco: either(mj, mj_err),
        })
    })
}

// ---------------------------------------------------------------------------------------------
// The environment.

/// A Gymnasium environment running in the embedded Python interpreter.
///
/// It holds Python objects as `Py<PyAny>` (which may cross threads) and attaches to the
/// interpreter for each call, so it is `Send` like every [`Env`].
pub struct GymEnv {
    id: String,
    env: Py<PyAny>,
    /// `env.step` and `env.reset`, looked up once.
    step_fn: Py<PyAny>,
    reset_fn: Py<PyAny>,
    /// `numpy.asarray`, to build actions and convert unusual observations.
    asarray: Py<PyAny>,
    observation_space: Space,
    action_space: Space,
    /// Gymnasium's `Discrete(n, start)` counts from `start`; ours always from 0.
    observation_start: i64,
    action_start: i64,
    /// For a Box action space: its numpy dtype, and its shape if not a plain vector.
    action_dtype: Option<Py<PyAny>>,
    action_shape: Option<Py<PyTuple>>,
    max_episode_steps: Option<usize>,
    /// The toy-text environments' `env.unwrapped.P`, read once, or why there is none.
    model: Result<TabularModel, String>,
    /// `false` until the first `reset`: Gymnasium refuses to step before it, and so do we.
    has_reset: bool,
    steps: usize,
    last_reward: Option<f64>,
    episode_return: f64,
}

/// Make the Gymnasium environment `id` (without any `gym:` prefix).
pub fn make(id: &str) -> EnvResult<GymEnv> {
    let bridge = bridge().map_err(|why| no_python_error(id, &why))?;
    Python::attach(|py| {
        let bridge = bridge.bind(py);
        let made = bridge
            .call_method1(intern!(py, "make"), (id, native::NATIVE_IDS.to_vec()))
            .and_then(|made| made.cast_into::<PyTuple>().map_err(PyErr::from));
        let made = match made {
            Ok(made) => made,
            Err(err) => {
                return Err(EnvError::Backend(format!(
                    "Gymnasium could not make {id}: {}",
                    describe_error(py, &err, Some(bridge))
                )))
            }
        };
        GymEnv::from_made(py, id, &made).map_err(|failure| match failure {
            Failure::Env(err) => err,
            Failure::Python(err) => EnvError::Backend(format!(
                "Gymnasium could not make {id}: {}",
                describe_error(py, &err, Some(bridge))
            )),
        })
    })
}

fn no_python_error(id: &str, why: &str) -> EnvError {
    EnvError::Backend(format!(
        "{id} is not a native environment, so it needs Python's Gymnasium, but {why}\n\
         Native environments: {}.",
        native::NATIVE_IDS.join(", ")
    ))
}

impl GymEnv {
    /// Build from what `gym_bridge.make` returned.
    fn from_made(py: Python<'_>, id: &str, made: &Bound<'_, PyTuple>) -> Result<GymEnv, Failure> {
        let tag: String = made.get_item(0)?.extract()?;
        if tag != "ok" {
            let kind: String = made.get_item(1)?.extract()?;
            return Err(Failure::Env(make_error(id, &kind, &made.get_item(2)?)));
        }
        let env = made.get_item(1)?;
        let refuse = |err: EnvError| {
            let _ = env.call_method0(intern!(py, "close"));
            Failure::Env(err)
        };
        let (observation_space, observation_start, _) =
            read_space(id, "observation", &made.get_item(2)?)?.map_err(&refuse)?;
        let (action_space, action_start, action_dtype) =
            read_space(id, "action", &made.get_item(3)?)?.map_err(&refuse)?;
        let max_episode_steps: Option<usize> = made.get_item(4)?.extract()?;
        let model = read_model(id, &observation_space, &action_space, &made.get_item(5)?)?;

        let numpy = py.import(intern!(py, "numpy"))?;
        let action_shape = match &action_space {
            Space::Box { shape, .. } if shape.len() != 1 => {
                Some(PyTuple::new(py, shape.iter().copied())?.unbind())
            }
            _ => None,
        };
        let action_dtype = match action_dtype {
            Some(dtype) => Some(
                numpy
                    .getattr(intern!(py, "dtype"))?
                    .call1((dtype,))?
                    .unbind(),
            ),
            None => None,
        };
        Ok(GymEnv {
            id: id.to_string(),
            step_fn: env.getattr(intern!(py, "step"))?.unbind(),
            reset_fn: env.getattr(intern!(py, "reset"))?.unbind(),
            env: env.unbind(),
            asarray: numpy.getattr(intern!(py, "asarray"))?.unbind(),
            observation_space,
            action_space,
            observation_start,
            action_start,
            action_dtype,
            action_shape,
            max_episode_steps,
            model,
            has_reset: false,
            steps: 0,
            last_reward: None,
            episode_return: 0.0,
        })
    }

    /// Turn `action` into the Python object `env.step` expects, clipping a continuous action
    /// to the Box bounds first (as the policies in Spinning Up do before stepping).
    fn action_object<'py>(
        &self,
        py: Python<'py>,
        action: &Action,
    ) -> Result<Bound<'py, PyAny>, Failure> {
        let bad = |msg: String| {
            Failure::Env(EnvError::BadAction {
                env: self.id.clone(),
                msg,
            })
        };
        match (&self.action_space, action) {
            (Space::Discrete(n), Action::Discrete(a)) if a < n => {
                let a = i64::try_from(*a).map_err(|_| bad(format!("action {a} is too large")))?;
                Ok((a + self.action_start).into_bound_py_any(py)?)
            }
            (Space::Discrete(n), Action::Discrete(a)) => Err(bad(format!(
                "action {a} is out of range: the action space is Discrete({n}), so use 0..{n}"
            ))),
            (Space::Discrete(n), Action::Continuous(v)) => Err(bad(format!(
                "expected a discrete action in 0..{n}, got the continuous action {v:?}"
            ))),
            (Space::Box { low, high, .. }, Action::Continuous(v)) => {
                if v.len() != low.len() {
                    return Err(bad(format!(
                        "expected {} action value(s), got {}: {v:?}",
                        low.len(),
                        v.len()
                    )));
                }
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(bad(format!(
                        "action values must be finite numbers, got {v:?}"
                    )));
                }
                let clipped = v
                    .iter()
                    .zip(low.iter().zip(high))
                    .map(|(x, (lo, hi))| x.max(*lo).min(*hi));
                let list = PyList::new(py, clipped)?;
                let array = match &self.action_dtype {
                    Some(dtype) => self.asarray.bind(py).call1((list, dtype.bind(py)))?,
                    None => self.asarray.bind(py).call1((list,))?,
                };
                match &self.action_shape {
                    Some(shape) => {
                        Ok(array.call_method1(intern!(py, "reshape"), (shape.bind(py),))?)
                    }
                    None => Ok(array),
                }
            }
            (Space::Box { low, .. }, Action::Discrete(a)) => Err(bad(format!(
                "expected a continuous action of {} value(s), got the discrete action {a}",
                low.len()
            ))),
        }
    }

    /// Copy an observation out of Python as `f32`s.
    fn observation(&self, py: Python<'_>, obs: &Bound<'_, PyAny>) -> Result<Vec<f32>, Failure> {
        let values = match &self.observation_space {
            Space::Discrete(_) => {
                let index: i64 = obs.extract()?;
                vec![(index - self.observation_start) as f32]
            }
            Space::Box { .. } => read_floats(py, obs, self.asarray.bind(py))?,
        };
        let expected = self.observation_space.flat_dim();
        if values.len() != expected {
            return Err(Failure::Env(EnvError::Backend(format!(
                "{} returned an observation of {} values, but its space {} has {expected}",
                self.id,
                values.len(),
                self.observation_space
            ))));
        }
        Ok(values)
    }
}

/// Read a numpy array (or anything array-like) into `f32`s. float32 and float64 arrays are
/// copied straight from their memory through the buffer protocol; other dtypes are
/// converted by numpy first.
fn read_floats(
    py: Python<'_>,
    obs: &Bound<'_, PyAny>,
    asarray: &Bound<'_, PyAny>,
) -> PyResult<Vec<f32>> {
    if let Ok(buffer) = PyUntypedBuffer::get(obs) {
        let values = if let Ok(typed) = buffer.as_typed::<f32>() {
            Some(typed.to_vec(py)?)
        } else if let Ok(typed) = buffer.as_typed::<f64>() {
            Some(typed.to_vec(py)?.into_iter().map(|x| x as f32).collect())
        } else {
            None
        };
        if let Some(values) = values {
            return Ok(values);
        }
    }
    let converted = asarray.call1((obs, intern!(py, "float32")))?;
    PyBuffer::<f32>::get(&converted)?.to_vec(py)
}

/// A space description from `gym_bridge.describe_space`: the space, the `start` of a
/// Discrete space, and the dtype of a Box. The inner `Err` refuses unsupported spaces.
type SpaceInfo = (Space, i64, Option<String>);

fn read_space(
    id: &str,
    what: &str,
    desc: &Bound<'_, PyAny>,
) -> PyResult<Result<SpaceInfo, EnvError>> {
    let kind: String = desc.get_item(0)?.extract()?;
    Ok(match kind.as_str() {
        "discrete" => {
            let n: usize = desc.get_item(1)?.extract()?;
            let start: i64 = desc.get_item(2)?.extract()?;
            Ok((Space::Discrete(n), start, None))
        }
        "box" => {
            let low: Vec<f32> = desc.get_item(1)?.extract()?;
            let high: Vec<f32> = desc.get_item(2)?.extract()?;
            let shape: Vec<usize> = desc.get_item(3)?.extract()?;
            let dtype: String = desc.get_item(4)?.extract()?;
            Ok((Space::Box { low, high, shape }, 0, Some(dtype)))
        }
        _ => {
            let name: String = desc.get_item(1)?.extract()?;
            Err(EnvError::Backend(format!(
                "{id} has a {name} {what} space; spinup-tutor supports only Box and Discrete spaces"
            )))
        }
    })
}

/// Why an id whose namespace (`ALE` in `ALE/Pong-v5`) no registered id has is unknown: the
/// namespace belongs to a package that registers it when imported.
fn namespace_hint(id: &str) -> String {
    let name = id.rsplit_once(':').map_or(id, |(_, rest)| rest);
    let namespace = name.split_once('/').map_or(name, |(ns, _)| ns);
    let pip = |package: &str| python_choice().pip_install(package);
    match namespace {
        "ALE" => format!(
            "the ALE namespace (Atari) comes with the package ale-py, which the Python the tutor \
             uses does not have. Install it with:  {}\n\
             Note that Atari observations are images, and the networks here are MLPs made for \
             vectors of numbers, as in Spinning Up.",
            pip("ale-py")
        ),
        _ => format!(
            "no package has registered the namespace '{namespace}'. A namespace comes from a \
             package that registers it when imported: install that package, and write \
             --env module:{id} to have the tutor import it first."
        ),
    }
}

/// The message for a failure `gym_bridge.make` reported as `("error", kind, detail)`.
fn make_error(id: &str, kind: &str, detail: &Bound<'_, PyAny>) -> EnvError {
    let native_ids = native::NATIVE_IDS.join(", ");
    let suggestions = |detail: &Bound<'_, PyAny>| -> String {
        let matches: Vec<String> = detail.extract().unwrap_or_default();
        if matches.is_empty() {
            String::new()
        } else {
            format!(" Did you mean {}?", matches.join(", "))
        }
    };
    match kind {
        "no-gymnasium" => EnvError::UnknownId(format!(
            "{id} is not a native environment.{}\n{}\nNative environments: {native_ids}.",
            suggestions(detail),
            no_gymnasium_message("not installed"),
        )),
        "unknown" => EnvError::UnknownId(format!(
            "unknown environment id '{id}': neither native nor registered in Gymnasium.{}\n\
             Native environments: {native_ids}.\n\
             Gymnasium's ids: python -c \"import gymnasium; gymnasium.pprint_registry()\"",
            suggestions(detail),
        )),
        "no-namespace" => EnvError::UnknownId(format!(
            "{id} is not registered in Gymnasium: {}",
            namespace_hint(id)
        )),
        "no-mujoco" => EnvError::Backend(format!("{id}: {}", no_mujoco_message())),
        _ => {
            // "dependency": Gymnasium's DependencyNotInstalled, whose text names the pip command.
            let detail: String = detail.extract().unwrap_or_default();
            EnvError::Backend(format!(
                "{id} needs a package that is not installed: {detail}\n\
                 (install it for the Python the tutor uses: {} -m pip ...)",
                python_choice().python.display()
            ))
        }
    }
}

impl Env for GymEnv {
    fn id(&self) -> &str {
        &self.id
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> EnvResult<Vec<f32>> {
        let obs = with_python("resetting", &self.id, |py, _| {
            let kwargs = PyDict::new(py);
            kwargs.set_item(intern!(py, "seed"), seed)?;
            let out = self.reset_fn.bind(py).call((), Some(&kwargs))?;
            let out = out.cast_into::<PyTuple>()?;
            self.observation(py, &out.get_item(0)?)
        })?;
        self.has_reset = true;
        self.steps = 0;
        self.last_reward = None;
        self.episode_return = 0.0;
        Ok(obs)
    }

    fn step(&mut self, action: &Action) -> EnvResult<Step> {
        if !self.has_reset {
            return Err(EnvError::BadAction {
                env: self.id.clone(),
                msg: "step() was called before reset(); call reset() to start an episode"
                    .to_string(),
            });
        }
        let step = with_python("stepping", &self.id, |py, _| {
            let action = self.action_object(py, action)?;
            let out = self.step_fn.bind(py).call1((action,))?;
            let out = out.cast_into::<PyTuple>()?;
            if out.len() != 5 {
                return Err(Failure::Env(EnvError::Backend(format!(
                    "{}: step returned {} values; the tutor needs Gymnasium's 5-tuple \
                     (obs, reward, terminated, truncated, info), gymnasium >= 0.26",
                    self.id,
                    out.len()
                ))));
            }
            Ok(Step {
                obs: self.observation(py, &out.get_item(0)?)?,
                reward: out.get_item(1)?.extract()?,
                terminated: out.get_item(2)?.is_truthy()?,
                truncated: out.get_item(3)?.is_truthy()?,
            })
        })?;
        self.steps += 1;
        self.last_reward = Some(step.reward);
        self.episode_return += step.reward;
        Ok(step)
    }

    /// Gymnasium's text rendering is not available for most environments (MuJoCo has none),
    /// so this is one status line.
    fn render_text(&self) -> String {
        match self.last_reward {
            Some(reward) => format!(
                "{} (Gymnasium)  step {}  last reward {reward:+.3}  return {:+.2}",
                self.id, self.steps, self.episode_return
            ),
            None => format!("{} (Gymnasium)  step {}", self.id, self.steps),
        }
    }

    fn max_episode_steps(&self) -> Option<usize> {
        self.max_episode_steps
    }

    fn tabular_model(&self) -> Result<&TabularModel, String> {
        self.model.as_ref().map_err(String::clone)
    }
}

/// One outcome of `P[s][a]` as the bridge hands it over: (probability, next state, reward,
/// terminated).
type PyOutcome = (f64, i64, f64, bool);

/// The model `gym_bridge.tabular_model` read (None, a reason it is unusable, or
/// `(rows, initial)`), checked: every state and action has outcomes whose probabilities sum to 1,
/// every next state exists, and the start distribution covers the states and sums to 1.
fn read_model(
    id: &str,
    obs: &Space,
    act: &Space,
    item: &Bound<'_, PyAny>,
) -> Result<Result<TabularModel, String>, Failure> {
    if item.is_none() {
        return Ok(Err(format!(
            "{id} (Gymnasium) exposes no model P: planning needs Discrete observations and \
             actions and a dict `env.unwrapped.P`, as Gymnasium's toy-text environments have"
        )));
    }
    if let Ok(reason) = item.extract::<String>() {
        return Ok(Err(format!("{id} (Gymnasium): {reason}")));
    }
    let (Space::Discrete(n_states), Space::Discrete(n_actions)) = (obs, act) else {
        return Ok(Err(format!("{id} (Gymnasium) has no Discrete spaces")));
    };
    let (rows, initial): (Vec<Vec<Vec<PyOutcome>>>, Option<Vec<f64>>) = item.extract()?;
    let bad = |what: String| Ok(Err(format!("{id} (Gymnasium): env.unwrapped.P{what}")));
    let mut p = Vec::with_capacity(rows.len());
    for (s, row) in rows.into_iter().enumerate() {
        let mut outs_of_s = Vec::with_capacity(row.len());
        for (a, outs) in row.into_iter().enumerate() {
            let total: f64 = outs.iter().map(|o| o.0).sum();
            if outs.is_empty() || (total - 1.0).abs() > 1e-6 {
                return bad(format!("[{s}][{a}]'s probabilities sum to {total}, not 1"));
            }
            let mut list = Vec::with_capacity(outs.len());
            for (prob, next, reward, terminated) in outs {
                if next < 0 || next as usize >= *n_states || !prob.is_finite() || prob < 0.0 {
                    return bad(format!(
                        "[{s}][{a}] has the outcome ({prob}, {next}, ...): a probability must be \
                         in [0, 1] and a next state in 0..{n_states}"
                    ));
                }
                list.push(Outcome {
                    prob,
                    next: next as usize,
                    reward,
                    terminated,
                });
            }
            outs_of_s.push(list);
        }
        p.push(outs_of_s);
    }
    let Some(initial) = initial else {
        return bad(" comes without `initial_state_distrib`, the start-state distribution".into());
    };
    let total: f64 = initial.iter().sum();
    if initial.len() != *n_states || (total - 1.0).abs() > 1e-6 {
        return bad(format!(
            " comes with a start distribution of {} entries summing to {total}, not {n_states} \
             summing to 1",
            initial.len()
        ));
    }
    Ok(Ok(TabularModel {
        n_states: *n_states,
        n_actions: *n_actions,
        p,
        initial,
    }))
}

impl GymEnv {
    /// The Python environment object, for tests and experiments (e.g. `env.unwrapped.state`).
    pub fn python_env(&self) -> &Py<PyAny> {
        &self.env
    }
}

impl Drop for GymEnv {
    fn drop(&mut self) {
        // Let Gymnasium release what it holds (windows, simulators). Errors do not matter now.
        let _ = Python::try_attach(|py| {
            let _ = self.env.bind(py).call_method0(intern!(py, "close"));
        });
    }
}
