//! Child processes stopped cleanly: SIGTERM, a grace period for the child
//! to remove its iceoryx2 resources, then SIGKILL ([`terminate`]), and a
//! child that is stopped so when dropped, its output in a log file
//! ([`Guard`]). Used by `revctl demo` (its daemon and controller), the bench
//! (the daemon and the echo) and the end-to-end tests. Behind the `cli`
//! feature.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

/// How often [`terminate`] looks whether the child has exited.
const POLL: Duration = Duration::from_millis(5);

/// How long a [`Guard`]'s child has to exit on SIGTERM before SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

/// How a child ended under [`terminate`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// It had exited already, or exited on SIGTERM within the grace period.
    Exited(ExitStatus),
    /// It outlived the grace period and was killed (SIGKILL); its status,
    /// if waiting for it worked.
    Killed(Option<ExitStatus>),
}

impl Ended {
    /// The exit status, however it ended (`None`: it could not be waited for).
    pub fn status(self) -> Option<ExitStatus> {
        match self {
            Ended::Exited(s) => Some(s),
            Ended::Killed(s) => s,
        }
    }
}

/// Stops `child`: nothing if it has exited, else SIGTERM and up to `grace`
/// for it to exit, then SIGKILL. The child is reaped either way; calling
/// it again returns the same status.
pub fn terminate(child: &mut Child, grace: Duration) -> Ended {
    if let Ok(Some(s)) = child.try_wait() {
        return Ended::Exited(s);
    }
    // SAFETY: kill(2) on the pid of our own child, not yet reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let start = Instant::now();
    loop {
        if let Ok(Some(s)) = child.try_wait() {
            return Ended::Exited(s);
        }
        if start.elapsed() >= grace {
            break;
        }
        std::thread::sleep(POLL);
    }
    child.kill().ok();
    Ended::Killed(child.wait().ok())
}

/// A child process with stdin from `/dev/null` and stdout and stderr to a
/// log file, stopped with [`terminate`] (grace [`STOP_GRACE`]) when dropped.
#[derive(Debug)]
pub struct Guard {
    /// `None` once stopped.
    child: Option<Child>,
    name: String,
    log: PathBuf,
}

impl Guard {
    /// Starts `cmd` as `name` (for messages), its output to a new file `log`.
    pub fn spawn(name: &str, cmd: &mut Command, log: PathBuf) -> Result<Guard> {
        let out = File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
        cmd.stdin(Stdio::null())
            .stdout(out.try_clone()?)
            .stderr(out);
        let child = cmd.spawn().with_context(|| {
            format!(
                "cannot start {name} ({})",
                Path::new(cmd.get_program()).display()
            )
        })?;
        Ok(Guard {
            child: Some(child),
            name: name.to_owned(),
            log,
        })
    }

    /// The name it was started as.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The child's process id, until it is stopped.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// The last `n` lines of its log (fewer if it has fewer).
    pub fn log_tail(&self, n: usize) -> Vec<String> {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..]
            .iter()
            .map(|l| (*l).to_owned())
            .collect()
    }

    /// Its exit status if it has exited by itself (`None` while it runs, or
    /// once stopped).
    pub fn exited(&mut self) -> std::io::Result<Option<ExitStatus>> {
        match self.child.as_mut() {
            Some(c) => c.try_wait(),
            None => Ok(None),
        }
    }

    /// Fails if the child has exited, with the last 8 lines of its log.
    pub fn check(&mut self) -> Result<()> {
        if let Some(status) = self.exited()? {
            bail!(
                "{} exited early ({status}); its log:\n{}",
                self.name,
                self.log_tail(8).join("\n")
            );
        }
        Ok(())
    }

    /// Stops the child ([`terminate`], grace [`STOP_GRACE`]); fails if it
    /// exited with an error (with the last 8 lines of its log) or had to be
    /// killed.
    pub fn stop(mut self) -> Result<()> {
        match self.terminate() {
            Some(Ended::Exited(s)) if s.success() => Ok(()),
            Some(Ended::Exited(s)) => bail!(
                "{} exited with {s}; its log:\n{}",
                self.name,
                self.log_tail(8).join("\n")
            ),
            Some(Ended::Killed(_)) => bail!("{} did not stop on SIGTERM (killed)", self.name),
            None => Ok(()),
        }
    }

    /// How the child ended under [`terminate`]; `None` if it was stopped before.
    fn terminate(&mut self) -> Option<Ended> {
        let mut child = self.child.take()?;
        Some(terminate(&mut child, STOP_GRACE))
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        self.terminate();
    }
}

#[cfg(test)]
mod tests {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Command;

    use super::*;

    #[test]
    fn sigterm_stops_a_child_that_obeys_it() {
        let mut c = Command::new("sleep").arg("30").spawn().unwrap();
        let t = Instant::now();
        let ended = terminate(&mut c, Duration::from_secs(3));
        assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
        match ended {
            Ended::Exited(s) => assert_eq!(s.signal(), Some(libc::SIGTERM)),
            other => panic!("{other:?}"),
        }
        // Reaped: asking again gives the same status.
        assert_eq!(terminate(&mut c, Duration::ZERO), ended);
    }

    #[test]
    fn a_child_ignoring_sigterm_is_killed_after_the_grace_period() {
        let mut c = Command::new("sh")
            .args(["-c", "trap '' TERM; echo up; sleep 30"])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the trap is set.
        let mut line = String::new();
        std::io::BufRead::read_line(
            &mut std::io::BufReader::new(c.stdout.take().unwrap()),
            &mut line,
        )
        .unwrap();
        let t = Instant::now();
        let ended = terminate(&mut c, Duration::from_millis(300));
        assert!(t.elapsed() >= Duration::from_millis(300));
        let status = match ended {
            Ended::Killed(s) => s.expect("reaped"),
            other => panic!("{other:?}"),
        };
        assert_eq!(status.signal(), Some(libc::SIGKILL));
        assert_eq!(ended.status(), Some(status));
    }

    fn log(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("revctl-process-{}-{name}.log", std::process::id()))
    }

    #[test]
    fn a_guard_reports_an_early_exit_with_its_log_tail() {
        let path = log("early");
        let mut cmd = Command::new("sh");
        cmd.args([
            "-c",
            "for i in 1 2 3 4 5 6 7 8 9 10; do echo line$i; done; exit 3",
        ]);
        let mut g = Guard::spawn("the child", &mut cmd, path.clone()).unwrap();
        let t = Instant::now();
        while g.exited().unwrap().is_none() {
            assert!(t.elapsed() < Duration::from_secs(5), "sh did not exit");
            std::thread::sleep(POLL);
        }
        assert_eq!(g.log_tail(2), ["line9", "line10"]);
        assert_eq!(g.log_tail(20).len(), 10);
        let e = g.check().unwrap_err().to_string();
        assert!(
            e.starts_with("the child exited early (exit status: 3); its log:\nline3\n"),
            "{e}"
        );
        assert!(e.ends_with("line10"), "{e}");
        let e = g.stop().unwrap_err().to_string();
        assert!(
            e.starts_with("the child exited with exit status: 3; its log:"),
            "{e}"
        );
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn a_guard_stops_its_child_on_drop_and_stop_accepts_a_clean_exit() {
        let path = log("drop");
        let g = Guard::spawn("sleep", Command::new("sleep").arg("30"), path.clone()).unwrap();
        let pid = g.pid().unwrap() as libc::pid_t;
        drop(g);
        // Reaped: the pid is no child of ours any more.
        // SAFETY: waitpid on a pid with WNOHANG; no memory is passed.
        let r = unsafe { libc::waitpid(pid, std::ptr::null_mut(), libc::WNOHANG) };
        assert_eq!(r, -1, "the child was not reaped");

        let mut cmd = Command::new("sh");
        cmd.args(["-c", "trap 'exit 0' TERM; while :; do sleep 0.01; done"]);
        let mut g = Guard::spawn("sh", &mut cmd, path.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        g.check().unwrap();
        g.stop().unwrap();
        let e = Guard::spawn("nothing", &mut Command::new("/nonexistent/x"), path.clone())
            .unwrap_err()
            .to_string();
        assert_eq!(e, "cannot start nothing (/nonexistent/x)");
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn an_exited_child_is_left_alone() {
        let mut c = Command::new("true").spawn().unwrap();
        c.wait().unwrap();
        let ended = terminate(&mut c, Duration::from_secs(3));
        assert!(matches!(ended, Ended::Exited(s) if s.success()));
    }
}
