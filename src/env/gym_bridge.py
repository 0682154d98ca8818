"""The Python half of spinup-tutor's Gymnasium bridge (see src/env/gym.rs).

The tutor embeds a Python interpreter and loads this module into it. Rust calls `setup`,
`probe` and `make` here; the per-step calls (`env.reset`, `env.step`) go straight from Rust
to the Gymnasium environment, without a Python function in between.

Keeping the terminal clean: the tutor draws a full-screen TUI, so nothing Python prints may
reach the terminal unless the learner asked for `--verbose`. `setup` routes Python warnings,
`logging` records and anything written to `sys.stdout`/`sys.stderr` into `MESSAGES`, and
silences MuJoCo's own logger (which otherwise prints to stderr and writes MUJOCO_LOG.TXT into
the working directory).
"""

import collections
import difflib
import importlib.util
import io
import logging
import re
import sys
import threading
import traceback
import warnings

VERBOSE = False

# Environments may be made from several Rust threads at once (tests do). Python's imports are
# not safe against that for packages with circular imports, as Gymnasium's are, so making an
# environment (which imports its module) takes this lock. Waiting on it releases the GIL.
_IMPORT_LOCK = threading.RLock()

_ANSI_COLOUR = re.compile(r"\x1b\[[0-9;]*m")

# The last messages kept out of the terminal, newest last (`spinup::env::gym::take_messages`).
MESSAGES = collections.deque(maxlen=200)


def _record(text):
    text = _ANSI_COLOUR.sub("", str(text)).rstrip()
    if not text:
        return
    MESSAGES.append(text)
    if VERBOSE and sys.__stderr__ is not None:
        sys.__stderr__.write(text + "\n")
        sys.__stderr__.flush()


class _Recorder(io.TextIOBase):
    """A stand-in for sys.stdout / sys.stderr that records lines instead of printing them."""

    def __init__(self, original):
        super().__init__()
        self._original = original
        self._line = ""

    def writable(self):
        return True

    def write(self, text):
        if VERBOSE and self._original is not None:
            return self._original.write(text)
        self._line += text
        *lines, self._line = self._line.split("\n")
        for line in lines:
            _record(line)
        return len(text)

    def flush(self):
        if VERBOSE and self._original is not None:
            self._original.flush()


class _RecordHandler(logging.Handler):
    def emit(self, record):
        _record(f"{record.levelname} {record.name}: {record.getMessage()}")


def _show_warning(message, category, filename, lineno, file=None, line=None):
    _record(f"{category.__name__}: {message}")


def setup(verbose):
    """Called once, right after the interpreter starts."""
    set_verbose(verbose)
    sys.stdout = _Recorder(sys.__stdout__)
    sys.stderr = _Recorder(sys.__stderr__)
    warnings.showwarning = _show_warning
    logging.getLogger().addHandler(_RecordHandler(logging.WARNING))


def set_verbose(verbose):
    global VERBOSE
    VERBOSE = bool(verbose)


def take_messages():
    messages = list(MESSAGES)
    MESSAGES.clear()
    return messages


def format_exception(error, trace):
    """The full traceback of `error`, for --verbose."""
    return "".join(traceback.format_exception(type(error), error, trace or error.__traceback__))


def _version(module_name):
    """`(version, None)` if the module imports, else `(None, why)`."""
    if importlib.util.find_spec(module_name) is None:
        return None, "not installed"
    try:
        module = importlib.import_module(module_name)
    except Exception as error:  # a broken install: report it, never crash the tutor
        return None, f"{type(error).__name__}: {error}"
    return str(getattr(module, "__version__", "unknown version")), None


def probe(with_mujoco):
    """Facts for `spinup-tutor doctor` and for the bridge's error messages."""
    with _IMPORT_LOCK:
        # Packages installed since the last look are found only with fresh finder caches.
        importlib.invalidate_caches()
        gym_version, gym_error = _version("gymnasium")
        mj_version, mj_error = _version("mujoco") if with_mujoco else (None, None)
    return (
        sys.version.split()[0],
        sys.executable,
        sys.prefix,
        gym_version,
        gym_error,
        mj_version,
        mj_error,
    )


_mujoco_quiet = False


def quiet_mujoco():
    """Send MuJoCo's warnings to MESSAGES instead of stderr and MUJOCO_LOG.TXT."""
    global _mujoco_quiet
    if _mujoco_quiet or importlib.util.find_spec("mujoco") is None:
        return
    import mujoco

    # A user warning handler replaces MuJoCo's default one, which prints to stderr and
    # appends to MUJOCO_LOG.TXT in the working directory. Errors already become Python
    # exceptions (mujoco.FatalError) through the bindings' own handler.
    if hasattr(mujoco, "set_mju_user_warning"):
        mujoco.set_mju_user_warning(lambda message: _record(f"MuJoCo warning: {message}"))
    # MuJoCo 3.4+ also has a log configuration; turn its file and console output off.
    if hasattr(mujoco, "MjLogConfig"):
        try:
            config = mujoco.MjLogConfig.get()
            config.logto_file = False
            config.logto_console = False
            config.set()
        except Exception as error:
            _record(f"could not configure MuJoCo's log: {error}")
    _mujoco_quiet = True


def describe_space(space):
    """A space as plain values Rust can read: ("discrete", n, start), ("box", low, high,
    shape, dtype) or ("unsupported", type name)."""
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return ("discrete", int(space.n), int(space.start))
    if isinstance(space, spaces.Box):
        low = space.low.astype("float32").ravel().tolist()
        high = space.high.astype("float32").ravel().tolist()
        return ("box", low, high, [int(d) for d in space.shape], str(space.dtype))
    return ("unsupported", type(space).__name__)


def close_matches(env_id, candidates):
    """Ids that may be meant: the same id in other case, then every version of the names close
    to the name part (before "-v"), newest first. Names are compared without their versions, so
    "Nope-v9" does not suggest "Hopper-v5" for sharing "-v"."""
    by_lower = {c.lower(): c for c in candidates}
    matches = [by_lower[env_id.lower()]] if env_id.lower() in by_lower else []

    def name(s):
        return s.split("-v")[0].lower()

    by_name = {}
    for c in candidates:
        by_name.setdefault(name(c), []).append(c)
    for close in difflib.get_close_matches(name(env_id), list(by_name), n=3, cutoff=0.7):
        for match in sorted(by_name[close], reverse=True):
            if match not in matches:
                matches.append(match)
    return matches[:5]


def namespace_registered(env_id, registry):
    """False when env_id names a namespace ("ALE/Pong-v5") that no registered id has."""
    name = env_id.rsplit(":", 1)[-1]
    if "/" not in name:
        return True
    prefix = name.split("/", 1)[0] + "/"
    return any(key.startswith(prefix) for key in registry)


def make(env_id, native_ids):
    """Make a Gymnasium environment.

    Returns ("ok", env, observation space, action space, max_episode_steps, tabular model) or
    ("error", kind, detail) for the failures the tutor explains itself. Anything else raises.
    """
    with _IMPORT_LOCK:
        return _make(env_id, native_ids)


def _make(env_id, native_ids):
    if importlib.util.find_spec("gymnasium") is None:
        return ("error", "no-gymnasium", close_matches(env_id, native_ids))
    import gymnasium

    # "module:EnvId" asks Gymnasium to import `module` first, which registers more ids.
    if ":" not in env_id and env_id not in gymnasium.registry:
        if not namespace_registered(env_id, gymnasium.registry):
            return ("error", "no-namespace", "")
        return ("error", "unknown", close_matches(env_id, list(native_ids) + list(gymnasium.registry)))

    spec = gymnasium.registry.get(env_id)
    entry_point = str(getattr(spec, "entry_point", ""))
    if "mujoco" in entry_point:
        if importlib.util.find_spec("mujoco") is None:
            return ("error", "no-mujoco", "")
        quiet_mujoco()

    try:
        env = gymnasium.make(env_id)
    except gymnasium.error.DependencyNotInstalled as error:
        return ("error", "dependency", str(error))
    except gymnasium.error.NamespaceNotFound:
        return ("error", "no-namespace", "")
    except (gymnasium.error.NameNotFound, gymnasium.error.VersionNotFound):
        return ("error", "unknown", close_matches(env_id, list(native_ids) + list(gymnasium.registry)))
    if "mujoco" in sys.modules:
        quiet_mujoco()

    max_steps = env.spec.max_episode_steps if env.spec is not None else None
    try:
        model = tabular_model(env)
    except (ValueError, TypeError, KeyError) as error:
        model = f"env.unwrapped.P is not a usable model: {error}"
    return (
        "ok",
        env,
        describe_space(env.observation_space),
        describe_space(env.action_space),
        max_steps,
        model,
    )


def tabular_model(env):
    """The whole model of a finite MDP, for planning: Gymnasium's toy-text environments
    (FrozenLake, CliffWalking, Taxi) keep it in `env.unwrapped.P`, a dict of dicts with
    P[s][a] = [(probability, next state, reward, terminated), ...], and their start-state
    distribution in `initial_state_distrib`.

    Returns None when there is no such model (both spaces must be Discrete and P a dict), else
    (rows, initial) with rows[s][a] a list of (float, int, float, bool) counted from the spaces'
    `start`, and initial a list of floats or None. A P that does not cover every state and action
    raises ValueError naming what is missing (make() passes its message on instead of a model).
    """
    import gymnasium

    obs_space, act_space = env.observation_space, env.action_space
    if not (isinstance(obs_space, gymnasium.spaces.Discrete)
            and isinstance(act_space, gymnasium.spaces.Discrete)):
        return None
    table = getattr(env.unwrapped, "P", None)
    if not isinstance(table, dict):
        return None
    s0, a0 = int(obs_space.start), int(act_space.start)
    rows = []
    for s in range(s0, s0 + int(obs_space.n)):
        if s not in table:
            raise ValueError(f"env.unwrapped.P has no entry for state {s}")
        row = []
        for a in range(a0, a0 + int(act_space.n)):
            if a not in table[s]:
                raise ValueError(f"env.unwrapped.P[{s}] has no entry for action {a}")
            row.append([(float(p), int(s2) - s0, float(r), bool(d)) for p, s2, r, d in table[s][a]])
        rows.append(row)
    initial = getattr(env.unwrapped, "initial_state_distrib", None)
    if initial is not None:
        initial = [float(x) for x in initial]
    return rows, initial
