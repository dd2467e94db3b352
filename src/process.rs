//! Child processes stopped cleanly: SIGTERM, a grace period for the child
//! to remove its iceoryx2 resources, then SIGKILL. Used by `revctl demo`
//! (its daemon and controller), the bench (the daemon and the echo) and the
//! end-to-end tests. Behind the `cli` feature.

use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

/// How often [`terminate`] looks whether the child has exited.
const POLL: Duration = Duration::from_millis(5);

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

    #[test]
    fn an_exited_child_is_left_alone() {
        let mut c = Command::new("true").spawn().unwrap();
        c.wait().unwrap();
        let ended = terminate(&mut c, Duration::from_secs(3));
        assert!(matches!(ended, Ended::Exited(s) if s.success()));
    }
}
