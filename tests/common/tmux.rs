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
