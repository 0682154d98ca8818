//! A tmux server of the tests' own, for the end-to-end tests that drive the real binary in a
//! pseudo-terminal (`send-keys` in, `capture-pane` out).

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// A tmux server on its own socket with one session `session`, killed when dropped.
pub struct Tmux {
    pub socket: String,
    pub session: &'static str,
    /// The pause after each key, so the app has drawn before the next one arrives.
    pub key_delay: Duration,
}

impl Tmux {
    pub fn cmd(&self, args: &[&str]) -> Output {
        Command::new("tmux")
            .arg("-L")
            .arg(&self.socket)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("running tmux {args:?}: {e}"))
    }

    /// Send keys (tmux key names such as `Enter`, `Down`, `C-u`, or literal text).
    pub fn keys(&self, keys: &[&str]) {
        for k in keys {
            let out = self.cmd(&["send-keys", "-t", self.session, k]);
            assert!(out.status.success(), "send-keys {k}: {out:?}");
            std::thread::sleep(self.key_delay);
        }
    }

    /// Type text literally (it may start with `-`).
    pub fn text(&self, text: &str) {
        let out = self.cmd(&["send-keys", "-t", self.session, "-l", "--", text]);
        assert!(out.status.success(), "send-keys -l {text}: {out:?}");
        std::thread::sleep(Duration::from_millis(120));
    }

    pub fn screen(&self) -> String {
        let out = self.cmd(&["capture-pane", "-p", "-t", self.session]);
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Wait until the screen satisfies `pred`; panic with the screen after `secs`.
    pub fn wait_for(&self, what: &str, secs: u64, pred: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let s = self.screen();
            if pred(&s) {
                return s;
            }
            if start.elapsed() > Duration::from_secs(secs) {
                panic!("timed out waiting for {what}; the screen was:\n{s}");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    pub fn wait_text(&self, needle: &str, secs: u64) -> String {
        self.wait_for(&format!("“{needle}”"), secs, |s| s.contains(needle))
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .arg("-L")
            .arg(&self.socket)
            .arg("kill-server")
            .output();
    }
}

/// Single quotes for the shell.
pub fn sh(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// Whether tmux runs here. Without it the calling test is to return early: a note says it was
/// skipped, and under `CI` (where tmux must be installed) this fails instead.
pub fn tmux_or_skip(test: &str) -> bool {
    let have_tmux = Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have_tmux {
        assert!(
            std::env::var_os("CI").is_none(),
            "tmux is needed for the TUI end-to-end tests (apt-get install -y tmux)"
        );
        eprintln!("SKIPPED {test}: tmux is not installed (apt-get install -y tmux)");
    }
    have_tmux
}

/// The tutor (`bin`, on the project's lessons) in a new 80x24 tmux pane with a bare
/// environment: HOME, SPINUP_TUTOR_HOME and the working folder (where `data/` goes) are
/// `home`, `tutor` and `work` under `tmp`. Returns once the course map is drawn.
pub fn start_tutor(tmp: &Path, bin: &Path, session: &'static str, socket: String) -> Tmux {
    let (home, tutor_home, work) = (tmp.join("home"), tmp.join("tutor"), tmp.join("work"));
    for d in [&home, &tutor_home, &work] {
        std::fs::create_dir_all(d).expect("create a folder");
    }
    let lessons = Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons");
    let tmux = Tmux {
        session,
        key_delay: Duration::from_millis(80),
        socket,
    };
    let command = format!(
        "cd {} && env -i PATH=\"$PATH\" HOME={} TERM=xterm-256color SPINUP_TUTOR_HOME={} \
         SPINUP_LESSONS_DIR={} {}",
        sh(&work),
        sh(&home),
        sh(&tutor_home),
        sh(&lessons),
        sh(bin)
    );
    let out = tmux.cmd(&[
        "-f",
        "/dev/null",
        "new-session",
        "-d",
        "-s",
        session,
        "-x",
        "80",
        "-y",
        "24",
        &command,
    ]);
    assert!(out.status.success(), "tmux new-session: {out:?}");
    tmux.wait_text("course map", 20);
    tmux
}
