//! The Gymnasium bridge (src/env/gym.rs): reset, step, spaces, truncation and action
//! clipping through Python's Gymnasium, and the messages for what is missing.
//!
//! These tests need Python's `gymnasium` (and `mujoco` for HalfCheetah);
//! `scripts/setup-python.sh` installs both into the project's .venv. Without them the tests
//! fail, unless the learner chose the native-only tutor (`tests/common/deps.rs`). Built
//! without the `gymnasium` feature, only the last test runs.

#[path = "common/deps.rs"]
mod deps;

#[cfg(feature = "gymnasium")]
mod bridge {
    use pyo3::prelude::*;
    use spinup::env::gym::{self, GymEnv};
    use spinup::env::{self, Action, Env, EnvError, Space};

    /// `true` if Gymnasium is importable; otherwise skips (only where the learner chose the
    /// native-only tutor) or fails the test (see tests/common/deps.rs).
    fn gymnasium_or_skip() -> bool {
        super::deps::gymnasium()
    }

    /// Overwrite `env.unwrapped.state` in Python.
    fn set_python_state(env: &GymEnv, state: &[f64]) {
        Python::attach(|py| -> PyResult<()> {
            let numpy = py.import("numpy")?;
            let array = numpy.call_method1("array", (state.to_vec(),))?;
            env.python_env()
                .bind(py)
                .getattr("unwrapped")?
                .setattr("state", array)
        })
        .expect("setting env.unwrapped.state");
    }

    #[test]
    fn cartpole_through_gymnasium_has_gymnasiums_spaces_and_seeding() {
        if !gymnasium_or_skip() {
            return;
        }
        let mut env = env::make("gym:CartPole-v1").expect("gym:CartPole-v1");
        assert_eq!(env.id(), "CartPole-v1");
        assert_eq!(env.action_space(), &Space::Discrete(2));
        assert_eq!(env.observation_space().flat_dim(), 4);
        assert!(env.observation_space().to_string().contains("Box"));
        assert_eq!(env.max_episode_steps(), Some(500));

        let first = env.reset(Some(7)).expect("reset");
        assert_eq!(first.len(), 4);
        assert!(first.iter().all(|x| x.abs() <= 0.05), "{first:?}");
        assert_eq!(
            env.reset(Some(7)).expect("reset"),
            first,
            "same seed, same start"
        );
        assert_ne!(env.reset(Some(8)).expect("reset"), first);

        let step = env.step(&Action::Discrete(1)).expect("step");
        assert_eq!(step.obs.len(), 4);
        assert_eq!(step.reward, 1.0);
        assert!(!step.terminated && !step.truncated);
        let frame = env.render_text();
        assert!(
            frame.contains("step 1") && frame.contains("+1.000"),
            "{frame}"
        );
    }

    #[test]
    fn cartpole_is_truncated_by_gymnasiums_time_limit() {
        if !gymnasium_or_skip() {
            return;
        }
        let mut env = gym::make("CartPole-v1").expect("CartPole-v1");
        env.reset(Some(0)).expect("reset");
        for step in 1..=500 {
            // Hold the pole upright so that only the time limit can end the episode.
            set_python_state(&env, &[0.0; 4]);
            let result = env.step(&Action::Discrete(step % 2)).expect("step");
            assert!(!result.terminated, "step {step}");
            assert_eq!(result.truncated, step == 500, "step {step}");
        }
    }

    #[test]
    fn pendulum_actions_beyond_the_bounds_act_as_the_bounds() {
        if !gymnasium_or_skip() {
            return;
        }
        let mut clipped = env::make("gym:Pendulum-v1").expect("gym:Pendulum-v1");
        let mut at_bound = env::make("gym:Pendulum-v1").expect("gym:Pendulum-v1");
        assert_eq!(clipped.action_space(), &Space::uniform_box(-2.0, 2.0, 1));
        assert_eq!(
            clipped.reset(Some(3)).expect("reset"),
            at_bound.reset(Some(3)).expect("reset")
        );
        for (wild, bound) in [(10.0, 2.0), (-50.0, -2.0), (1e30, 2.0)] {
            let a = clipped.step(&Action::Continuous(vec![wild])).expect("step");
            let b = at_bound
                .step(&Action::Continuous(vec![bound]))
                .expect("step");
            assert_eq!(a, b, "action {wild} should act as {bound}");
        }
        // 200 steps, never terminated: truncated at the last one.
        for step in 4..=200 {
            let result = clipped.step(&Action::Continuous(vec![0.0])).expect("step");
            assert_eq!((result.terminated, result.truncated), (false, step == 200));
        }
    }

    /// Register a tiny Gymnasium environment whose observation is the action it received.
    fn register_echo_env() {
        Python::attach(|py| -> PyResult<()> {
            let code = c"
import gymnasium
import numpy as np

class Echo(gymnasium.Env):
    def __init__(self, shape):
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape, dtype=np.float32)
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, shape, dtype=np.float64)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(self.observation_space.shape), {}

    def step(self, action):
        assert action.dtype == np.float32 and action.shape == self.action_space.shape
        if np.all(action == 0.5):
            raise ValueError('0.5 everywhere is not allowed')
        return np.array(action, dtype=np.float64), 0.0, False, False, {}

for name, shape in [('Echo-v0', (3,)), ('EchoGrid-v0', (2, 2))]:
    if f'spinup-test/{name}' not in gymnasium.registry:
        gymnasium.register(f'spinup-test/{name}', entry_point=lambda shape=shape: Echo(shape),
                           disable_env_checker=True)
";
            py.run(code, None, None)
        })
        .expect("registering the echo environments");
    }

    #[test]
    fn continuous_actions_are_clipped_before_python_sees_them() {
        if !gymnasium_or_skip() {
            return;
        }
        register_echo_env();
        let mut env = env::make("spinup-test/Echo-v0").expect("echo env");
        env.reset(None).expect("reset");
        let step = env
            .step(&Action::Continuous(vec![5.0, -0.25, -7.0]))
            .expect("step");
        assert_eq!(step.obs, vec![1.0, -0.25, -1.0]);

        // A Box of shape (2, 2) takes 4 values, in row-major order.
        let mut grid = env::make("spinup-test/EchoGrid-v0").expect("echo grid");
        assert_eq!(grid.action_space().flat_dim(), 4);
        grid.reset(None).expect("reset");
        let step = grid
            .step(&Action::Continuous(vec![0.1, 0.2, 3.0, 0.4]))
            .expect("step");
        assert_eq!(step.obs, vec![0.1, 0.2, 1.0, 0.4]);
    }

    #[test]
    fn bad_actions_are_errors_not_panics() {
        if !gymnasium_or_skip() {
            return;
        }
        let mut env = env::make("gym:Pendulum-v1").expect("gym:Pendulum-v1");
        env.reset(Some(0)).expect("reset");
        for action in [
            Action::Discrete(0),
            Action::Continuous(vec![]),
            Action::Continuous(vec![0.0, 0.0]),
            Action::Continuous(vec![f32::NAN]),
        ] {
            assert!(
                matches!(env.step(&action), Err(EnvError::BadAction { .. })),
                "{action:?}"
            );
        }
        let mut cartpole = env::make("gym:CartPole-v1").expect("gym:CartPole-v1");
        cartpole.reset(Some(0)).expect("reset");
        for action in [Action::Discrete(2), Action::Continuous(vec![0.0])] {
            assert!(matches!(
                cartpole.step(&action),
                Err(EnvError::BadAction { .. })
            ));
        }
        assert!(cartpole.step(&Action::Discrete(1)).is_ok());
    }

    #[test]
    fn python_errors_are_one_line_without_a_traceback() {
        if !gymnasium_or_skip() {
            return;
        }
        register_echo_env();
        let mut env = env::make("spinup-test/Echo-v0").expect("echo env");
        // Like Gymnasium (and the native envs), no step before the first reset.
        let err = env
            .step(&Action::Continuous(vec![0.0; 3]))
            .expect_err("no reset");
        assert!(matches!(err, EnvError::BadAction { .. }), "{err}");
        env.reset(None).expect("reset");
        // The echo environment raises ValueError for this action.
        let err = env
            .step(&Action::Continuous(vec![0.5; 3]))
            .expect_err("ValueError");
        let msg = err.to_string();
        assert!(
            msg.contains("ValueError: 0.5 everywhere") && msg.contains("--verbose"),
            "{msg}"
        );
        assert!(
            !msg.contains("Traceback") && msg.lines().count() == 1,
            "{msg}"
        );
        // The environment is still usable.
        assert!(env.step(&Action::Continuous(vec![0.0; 3])).is_ok());
    }

    #[test]
    fn native_ids_stay_native_and_gym_prefix_forces_gymnasium() {
        if !gymnasium_or_skip() {
            return;
        }
        let native = env::make("CartPole-v1").expect("native CartPole");
        assert!(!native.render_text().contains("(Gymnasium)"));
        let mut bridged = env::make("gym:CartPole-v1").expect("gym:CartPole-v1");
        bridged.reset(Some(0)).expect("reset");
        assert!(bridged.render_text().contains("(Gymnasium)"));
        // An id that is not native goes to Gymnasium without the prefix.
        let mut frozen = env::make("FrozenLake-v1").expect("FrozenLake-v1");
        assert_eq!(frozen.observation_space(), &Space::Discrete(16));
        assert_eq!(frozen.reset(Some(0)).expect("reset"), vec![0.0]);
    }

    #[test]
    fn unknown_ids_list_native_ids_and_close_gymnasium_ids() {
        if !gymnasium_or_skip() {
            return;
        }
        for id in ["CartPol-v1", "gym:CartPol-v1", "halfcheetah-v5"] {
            let err = env::make(id).err().expect("unknown id");
            assert!(matches!(err, EnvError::UnknownId(_)), "{id}: {err}");
            let msg = err.to_string();
            assert!(msg.contains("Did you mean"), "{msg}");
            for native_id in spinup::env::native::NATIVE_IDS {
                assert!(msg.contains(native_id), "{msg}");
            }
        }
        let msg = env::make("CartPol-v1").err().expect("unknown").to_string();
        assert!(msg.contains("CartPole-v1"), "{msg}");
        let msg = env::make("halfcheetah-v5")
            .err()
            .expect("unknown")
            .to_string();
        assert!(msg.contains("HalfCheetah-v5"), "{msg}");
        let msg = env::make("NoSuchThing").err().expect("unknown").to_string();
        assert!(!msg.contains("Did you mean"), "{msg}");
        // Names are compared without their versions: sharing "-v" is not closeness.
        let msg = env::make("Nope-v9").err().expect("unknown").to_string();
        assert!(!msg.contains("Hopper"), "{msg}");
    }

    #[test]
    fn an_unregistered_namespace_names_its_package() {
        if !gymnasium_or_skip() {
            return;
        }
        // A namespace no package has registered (the test venv has no ale-py).
        let msg = env::make("NoSuchNamespace/Thing-v0")
            .err()
            .expect("unknown")
            .to_string();
        assert!(msg.contains("namespace 'NoSuchNamespace'"), "{msg}");
        assert!(msg.contains("--env module:"), "{msg}");
        if std::process::Command::new(spinup::env::gym::python_choice().python.as_os_str())
            .args(["-c", "import ale_py"])
            .status()
            .is_ok_and(|s| !s.success())
        {
            let msg = env::make("ALE/Pong-v5")
                .err()
                .expect("no ale-py")
                .to_string();
            assert!(msg.contains("-m pip install ale-py"), "{msg}");
        }
    }

    #[test]
    fn taxi_and_frozen_lake_give_discrete_observations_through_python() {
        if !gymnasium_or_skip() {
            return;
        }
        // Taxi-v4 has no native version: its plain id goes to Gymnasium.
        let mut taxi = env::make("Taxi-v4").expect("Taxi-v4");
        assert_eq!(taxi.observation_space(), &Space::Discrete(500));
        assert_eq!(taxi.action_space(), &Space::Discrete(6));
        assert_eq!(taxi.max_episode_steps(), Some(200));
        assert!(
            taxi.grid_world().is_none(),
            "Gymnasium's model stays in Python"
        );
        let first = taxi.reset(Some(3)).expect("reset");
        assert_eq!(first.len(), 1);
        assert!(
            first[0].fract() == 0.0 && (0.0..500.0).contains(&first[0]),
            "{first:?}"
        );
        assert_eq!(taxi.reset(Some(3)).expect("reset"), first, "seeded reset");
        // Gymnasium's Taxi: -1 a step, -10 for an illegal pickup (action 4 where no passenger
        // waits is illegal from almost every start); 200 steps and it is truncated.
        let mut truncated_at = None;
        for t in 1..=200 {
            let s = taxi.step(&Action::Discrete(t % 4)).expect("step");
            assert_eq!(s.obs.len(), 1);
            assert!((0.0..500.0).contains(&s.obs[0]));
            assert_eq!(s.reward, -1.0);
            assert!(!s.terminated, "moving never delivers");
            if s.truncated {
                truncated_at = Some(t);
                break;
            }
        }
        assert_eq!(truncated_at, Some(200));
        assert!(
            taxi.step(&Action::Discrete(6)).is_err(),
            "action 6 is out of range"
        );

        // gym:FrozenLake-v1 runs Gymnasium's lake; it plays like the native one.
        let mut lake = env::make("gym:FrozenLake-v1").expect("gym:FrozenLake-v1");
        assert_eq!(lake.observation_space(), &Space::Discrete(16));
        assert_eq!(lake.action_space(), &Space::Discrete(4));
        assert_eq!(lake.max_episode_steps(), Some(100));
        assert!(lake.grid_world().is_none());
        let native = env::make("FrozenLake-v1").expect("native lake");
        assert_eq!(native.observation_space(), lake.observation_space());
        assert!(native.grid_world().is_some());
        // Every step goes to a cell the native table allows from where it was, with its reward.
        let model = native.grid_world().unwrap().model().clone();
        let mut o = lake.reset(Some(0)).expect("reset");
        assert_eq!(o, vec![0.0]);
        let mut steps = 0;
        for ep in 0..20u64 {
            if ep > 0 {
                o = lake.reset(None).expect("reset");
            }
            loop {
                let s0 = o[0] as usize;
                let a = (steps * 7 + ep as usize) % 4;
                let st = lake.step(&Action::Discrete(a)).expect("step");
                steps += 1;
                let s1 = st.obs[0] as usize;
                let allowed = model.p[s0][a].iter().find(|x| x.next == s1);
                let out = allowed.unwrap_or_else(|| panic!("{s0} -{a}-> {s1} is not in P"));
                assert_eq!((st.reward, st.terminated), (out.reward, out.terminated));
                o = st.obs;
                if st.terminated || st.truncated {
                    break;
                }
            }
        }
        assert!(steps > 20);
    }

    #[test]
    fn planning_reads_gymnasiums_model_p_through_the_bridge() {
        if !gymnasium_or_skip() {
            return;
        }
        // Gymnasium's grid worlds have the same models as the native ones: every P[s][a]
        // outcome with its probability, reward and ending, and the same start distribution.
        for id in ["FrozenLake-v1", "FrozenLake8x8-v1", "CliffWalking-v1"] {
            let theirs = env::make(&format!("gym:{id}")).expect("Gymnasium's grid world");
            let theirs = theirs.tabular_model().expect("its P").clone();
            let native = env::make(id).unwrap();
            let ours = native.tabular_model().unwrap();
            assert_eq!(
                (theirs.n_states, theirs.n_actions),
                (ours.n_states, 4),
                "{id}"
            );
            assert_eq!(theirs.initial, ours.initial, "{id}");
            // (probability, expected reward, probability of ending) of reaching `next`.
            let to =
                |m: &spinup::env::native::grid::TabularModel, s: usize, a: usize, next: usize| {
                    let outs = m.p[s][a].iter().filter(|o| o.next == next);
                    outs.fold((0.0, 0.0, 0.0), |(p, r, d), o| {
                        (
                            p + o.prob,
                            r + o.prob * o.reward,
                            d + o.prob * f64::from(u8::from(o.terminated)),
                        )
                    })
                };
            for s in 0..ours.n_states {
                for a in 0..4 {
                    for next in 0..ours.n_states {
                        let (pt, rt, dt) = to(&theirs, s, a, next);
                        let (po, ro, d_o) = to(ours, s, a, next);
                        assert!(
                            (pt - po).abs() < 1e-12 && (rt - ro).abs() < 1e-9 && (dt - d_o).abs() < 1e-12,
                            "{id}: P[{s}][{a}] -> {next}: Gymnasium ({pt}, {rt}, {dt}), ours ({po}, {ro}, {d_o})"
                        );
                    }
                }
            }
        }

        // Value iteration plans on it and its greedy policy, played in Python, reaches the
        // native optimum's success rate (0.74 on the slippery 4 x 4 lake with gamma 0.99).
        let dir = tempfile::tempdir().unwrap();
        let cfg = spinup::run::default_config("value_iteration").unwrap();
        let opts = spinup::algos::RunOptions::quiet(Some(dir.path()), "vi");
        let s = spinup::run::run_one("value_iteration", "gym:FrozenLake-v1", &cfg, opts).unwrap();
        let success = *s.column("SuccessRate").last().unwrap();
        assert!((0.70..=0.79).contains(&success), "success rate {success}");
        let opts = spinup::algos::RunOptions::quiet(Some(dir.path()), "pi");
        let s =
            spinup::run::run_one("policy_iteration", "gym:FrozenLake-v1", &cfg_pi(), opts).unwrap();
        assert!(*s.column("SuccessRate").last().unwrap() > 0.7);

        // Taxi has no native version and no grid the value map draws, but a model: planning
        // delivers the passenger from every start (mean return about +8).
        let taxi = env::make("Taxi-v4").expect("Taxi-v4");
        let m = taxi.tabular_model().expect("Taxi's P");
        assert_eq!((m.n_states, m.n_actions), (500, 6));
        let opts = spinup::algos::RunOptions::quiet(Some(dir.path()), "taxi");
        let s = spinup::run::run_one("value_iteration", "Taxi-v4", &cfg, opts).unwrap();
        assert_eq!(*s.column("SuccessRate").last().unwrap(), 1.0);
        let ret = *s.column("AverageEpRet").last().unwrap();
        assert!((5.0..=11.0).contains(&ret), "Taxi return {ret}");
    }

    fn cfg_pi() -> serde_json::Value {
        spinup::run::default_config("policy_iteration").unwrap()
    }

    #[test]
    fn ppo_runs_on_gymnasiums_frozen_lake_with_one_hot_observations() {
        if !gymnasium_or_skip() {
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = spinup::run::default_config("ppo").unwrap();
        cfg["steps_per_epoch"] = 300.into();
        cfg["epochs"] = 2.into();
        cfg["train_pi_iters"] = 5.into();
        cfg["train_v_iters"] = 5.into();
        let opts = spinup::algos::RunOptions::quiet(Some(dir.path()), "lake");
        let summary = spinup::run::run_one("ppo", "gym:FrozenLake-v1", &cfg, opts).unwrap();
        assert_eq!(summary.column("Epoch"), vec![0.0, 1.0]);
        let info: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("rs_save/model.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            info["observation_space"],
            serde_json::json!({"Discrete": 16})
        );
        let policy = spinup::algos::policy::load_policy(dir.path(), -1).unwrap();
        let mut rng = spinup::nn::seeded_rng(0);
        let a = policy.act(&[5.0], true, &mut rng).unwrap();
        assert!(a.len() == 1 && a[0] < 4.0, "{a:?}");
        assert!(
            policy.act(&[16.0], true, &mut rng).is_err(),
            "state 16 is off the map"
        );
    }

    #[test]
    fn spaces_other_than_box_and_discrete_are_refused_by_name() {
        if !gymnasium_or_skip() {
            return;
        }
        let msg = env::make("Blackjack-v1")
            .err()
            .expect("Tuple space")
            .to_string();
        assert!(
            msg.contains("Tuple") && msg.contains("Box and Discrete"),
            "{msg}"
        );
    }

    #[test]
    fn half_cheetah_makes_and_steps_without_littering() {
        if !gymnasium_or_skip() {
            return;
        }
        if !super::deps::mujoco() {
            return;
        }
        let log = std::path::Path::new("MUJOCO_LOG.TXT");
        let log_existed = log.exists();
        let mut env = env::make("HalfCheetah-v5").expect("HalfCheetah-v5");
        assert_eq!(env.observation_space().flat_dim(), 17);
        assert_eq!(env.action_space(), &Space::uniform_box(-1.0, 1.0, 6));
        assert_eq!(env.max_episode_steps(), Some(1000));
        let obs = env.reset(Some(0)).expect("reset");
        assert_eq!(obs.len(), 17);
        for i in 0..20 {
            let action = Action::Continuous(vec![if i % 2 == 0 { 1.0 } else { -3.0 }; 6]);
            let step = env.step(&action).expect("step");
            assert_eq!(step.obs.len(), 17);
            assert!(step.reward.is_finite());
            assert!(!step.terminated && !step.truncated);
        }
        assert!(env.render_text().contains("step 20"));
        assert!(
            log_existed || !log.exists(),
            "MuJoCo wrote MUJOCO_LOG.TXT into the working directory"
        );
    }

    #[test]
    fn doctor_reports_python_and_packages() {
        if !gymnasium_or_skip() {
            return;
        }
        let dir = std::env::temp_dir().join(format!("spinup-doctor-{}", std::process::id()));
        let report = spinup::doctor::doctor_report(&dir);
        assert!(
            report.contains("gymnasium") && report.contains("writable"),
            "{report}"
        );
        assert!(report.contains("CartPole-v1"), "{report}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[cfg(not(feature = "gymnasium"))]
#[test]
fn gymnasium_ids_ask_for_a_rebuild_with_the_feature() {
    use spinup::env::{self, EnvError};
    for id in ["HalfCheetah-v5", "gym:CartPole-v1"] {
        let err = env::make(id).err().expect("no bridge in this build");
        assert!(matches!(err, EnvError::UnknownId(_)));
        let msg = err.to_string();
        assert!(msg.contains("cargo build --release"), "{msg}");
        assert!(msg.contains("pip install gymnasium"), "{msg}");
    }
    assert!(env::make("CartPole-v1").is_ok(), "native envs still work");
    let report = spinup::doctor::doctor_report(&std::env::temp_dir());
    assert!(
        report.contains("without the `gymnasium` feature"),
        "{report}"
    );
}
