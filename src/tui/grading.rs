//! What the TUI needs from the grader ([`crate::grade`]), in one place.
//!
//! The TUI checks an exercise the way the learner would on the command line: it runs
//! `spinup-tutor check ID --json` as a child process and reads the JSON lines described in
//! [`crate::grade::events`] (parsed with the grader's own [`Event`] type, so both sides always
//! agree). `hint`, `reset` and `solution` are run the same way, so the progress file
//! (`exercises.json`, [`crate::grade::state`]) is only ever written by the grader.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

pub use crate::grade::events::Event;
use crate::grade::state::{ExerciseState, StateFile};

/// One exercise as the TUI lists it: the grader's entry plus a short task description.
#[derive(Clone, Copy)]
pub struct Exercise {
    pub id: &'static str,
    pub title: &'static str,
    /// One paragraph, shown beside the list.
    pub task: &'static str,
    /// The grader's description (file, stub, solution).
    pub grade: &'static crate::grade::Exercise,
}

const TASKS: &[(&str, &str)] = &[
    (
        "1.1",
        "Write the log-likelihood of samples x under diagonal Gaussians given their means mu \
         and log standard deviations log_std, one number per row. The check compares your \
         function with a known-correct one on random batches.",
    ),
    (
        "1.2",
        "Build the Gaussian actor of PPO: an MLP for the mean and state-independent log \
         standard deviations, able to sample actions and give their log-probabilities. The \
         check trains PPO with it and looks at the returns of the last epochs.",
    ),
    (
        "1.3",
        "Fill in TD3's mathematics: target actions with clipped noise, the clipped double-Q \
         target, the Q loss and the policy loss. The check trains your TD3 for a short run and \
         reports the learning progress.",
    ),
    (
        "2.1",
        "Compare TRPO with a fitted value function (train_v_iters 80) against an untrained \
         one (train_v_iters 0), three seeds each; the check runs the experiment, then asks \
         what it shows.",
    ),
    (
        "2.2",
        "DDPG with the normal network builder and with a buggy one, three seeds each. How big \
         is the difference? Find the bug; the check runs the experiment and asks about it.",
    ),
    (
        "0.1",
        "Write discount_cumsum (the discounted sum of what is still to come, for every step) \
         and the reward-to-go of every step of a buffer holding several episodes, each sum \
         stopping at its episode's end. The check compares both with a reference.",
    ),
    (
        "0.2",
        "Write the Bellman optimality backup of value iteration: for every state, the \
         expected reward plus discounted next value of each action over the model's outcomes, \
         the best of them and its action. The check compares it with a reference, then runs \
         value iteration with it on FrozenLake and CliffWalking.",
    ),
    (
        "0.3",
        "Write tabular Q-learning's two pieces: epsilon-greedy action choice with random tie \
         breaking, and the update of Q(s, a) towards r + gamma max Q(s', .). The check compares \
         them with a reference, then trains on FrozenLake-v1 and CliffWalking-v1.",
    ),
    (
        "3.6",
        "Write DQN's loss for a minibatch: the online network's Q(s, a) at the actions taken, \
         the target r + gamma (1 - d) max Q_targ(s', .) from the target network with no \
         gradient through it (double DQN as an option), and the Huber or squared loss. The \
         check compares values and gradients with a reference, then trains DQN on CartPole-v1.",
    ),
    (
        "3.1",
        "Write the weights of the simplest policy gradient (R(tau) or reward-to-go) and the \
         loss whose gradient is the policy gradient estimate. The check compares values and \
         gradients with the reference, then trains a CartPole-v1 policy with them.",
    ),
    (
        "3.2",
        "Write the on-policy buffer's finish-path step: GAE-lambda advantages and value \
         targets, bootstrapping with V(s_T) when a path is cut and not after a terminal state, \
         and the buffer-wide normalisation of the advantages. The check compares them with a \
         reference, then trains PPO on CartPole-v1 with them.",
    ),
    (
        "3.3",
        "Write PPO-clip's policy loss from the new and old log-probabilities and the \
         advantages, with the approximate KL and the clip fraction PPO logs. The check compares \
         values and gradients with a reference, then trains PPO on CartPole-v1 with it.",
    ),
    (
        "3.4",
        "Write TRPO's step: conjugate gradient on the Fisher-vector product, the step size from \
         the KL limit, and the backtracking line search that accepts a step only if the KL \
         stays within delta and the surrogate improves. The check runs it on exact problems.",
    ),
    (
        "3.5",
        "Write SAC's losses: a tanh-squashed Gaussian sample with its log-probability in the \
         stable form, the entropy-regularised Q target and loss, and the policy loss with \
         alpha. The check compares values and gradients with a reference.",
    ),
];

/// Every exercise, in order.
pub fn exercises() -> Vec<Exercise> {
    crate::grade::track()
        .into_iter()
        .map(|g| Exercise {
            id: g.id,
            title: g.title,
            task: TASKS
                .iter()
                .find(|(id, _)| *id == g.id)
                .map_or("", |(_, t)| t),
            grade: g,
        })
        .collect()
}

pub fn exercise(id: &str) -> Option<Exercise> {
    exercises().into_iter().find(|e| e.id == id)
}

/// The words after the program name that check an exercise.
pub fn check_args(id: &str, env: Option<&str>) -> Vec<String> {
    let mut args = vec!["check".to_string(), id.to_string(), "--json".to_string()];
    if let Some(env) = env {
        args.extend(["--env".to_string(), env.to_string()]);
    }
    args
}

/// The workspace holding `exercises/`, as the grader finds it (else the source tree).
pub fn workspace_dir() -> PathBuf {
    crate::grade::workspace_root().unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// The learner's file of an exercise, if it has one, in the workspace `root`.
pub fn exercise_file(ex: &Exercise, root: &Path) -> Option<PathBuf> {
    ex.grade.file().map(|f| root.join(f))
}

/// The grader's progress file (`None`: not kept, as in tests).
pub fn state_file() -> Option<PathBuf> {
    StateFile::default_location().map(|f| f.path().to_path_buf())
}

/// Load the grader's progress (empty when there is no file).
pub fn load_state(path: Option<&Path>) -> ExerciseState {
    path.map(|p| StateFile::at(p).load()).unwrap_or_default()
}

/// "passed", "attempted" or "not started", as `spinup-tutor list` says.
pub fn saved_status(ex: &Exercise, state: &ExerciseState, workspace: &Path) -> &'static str {
    crate::grade::status(ex.grade, &state.record(ex.id), Some(workspace))
}

/// Run `EXE ARGS...` and return its standard output (or, when it fails, what it said).
pub fn run_tutor(exe: &Path, args: &[&str]) -> Result<String, String> {
    let out = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .env("NO_COLOR", "1")
        .output()
        .map_err(|e| format!("could not run {} {}: {e}", exe.display(), args.join(" ")))?;
    let stdout = String::from_utf8_lossy(&out.stdout).trim_end().to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).trim_end().to_string();
    if out.status.success() {
        Ok(stdout)
    } else if !stderr.is_empty() {
        Err(stderr)
    } else if !stdout.is_empty() {
        Err(stdout)
    } else {
        Err(format!(
            "{} {} failed ({})",
            exe.display(),
            args.join(" "),
            out.status
        ))
    }
}

/// The hints shown so far and one more (`spinup-tutor hint ID`).
pub fn hint(exe: &Path, id: &str) -> Result<String, String> {
    run_tutor(exe, &["hint", id])
}

/// Restore the exercise's starting file, keeping a backup (`spinup-tutor reset ID --yes`).
pub fn reset(exe: &Path, id: &str) -> Result<String, String> {
    run_tutor(exe, &["reset", id, "--yes"])
}

/// The worked solution (`spinup-tutor solution ID`; refused before a pass).
pub fn solution(exe: &Path, id: &str) -> Result<String, String> {
    run_tutor(exe, &["solution", id])
}

#[cfg(test)]
mod tests {

    #[test]
    fn check_args_pass_the_environment_on() {
        assert_eq!(super::check_args("1.1", None), ["check", "1.1", "--json"]);
        assert_eq!(
            super::check_args("2.1", Some("Acrobot-v1")),
            ["check", "2.1", "--json", "--env", "Acrobot-v1"]
        );
    }
    use super::*;

    #[test]
    fn every_exercise_has_a_task() {
        let all = exercises();
        let mut ids: Vec<&str> = all.iter().map(|e| e.id).collect();
        let mut known = crate::lessons::exercise_ids();
        ids.sort_unstable();
        known.sort_unstable();
        assert_eq!(ids, known);
        assert!(all.iter().all(|e| !e.task.is_empty()));
        assert!(exercise("2.1").is_some_and(|e| e.grade.file().is_none()));
    }
}
