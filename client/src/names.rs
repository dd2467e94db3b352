//! The daemon's robot and task names, from its description service: a
//! hypothesis or status carries pool indices and a pool hash; a hash with
//! no description yet makes the client ask again, so a daemon restarted
//! with another pool is never misnamed (until it answers, tasks read
//! `#index`). Used by `watch`, `demo` and `status`.

use std::time::{Duration, Instant};

use anyhow::Result;
use iceoryx2::prelude::*;
use revctl::config::DaemonConfig;
use revctl::description::Description;
use revctl::ipc::{self, Svc};

/// How long a client waits for the daemon's description.
const DESCRIBE_TIMEOUT: Duration = Duration::from_millis(1000);
/// An unanswered pool hash is asked for again after this long.
const DESCRIBE_RETRY: Duration = Duration::from_secs(1);

/// The daemon's robot and task names, from its description service.
#[derive(Default)]
pub struct Names {
    description: Option<Description>,
    /// The pool hash last asked for without an answer, and when.
    asked: Option<(u64, Instant)>,
}

impl Names {
    /// Asks the daemon for its description unless the names of `pool_hash`
    /// are known (an unanswered hash at most once per [`DESCRIBE_RETRY`]).
    /// Returns whether they are known now.
    pub fn learn(&mut self, node: &Node<Svc>, cfg: &DaemonConfig, pool_hash: u64) -> Result<bool> {
        if self.knows(pool_hash) {
            return Ok(true);
        }
        if self
            .asked
            .is_some_and(|(h, t)| h == pool_hash && t.elapsed() < DESCRIBE_RETRY)
        {
            return Ok(false);
        }
        if let Some(d) = ipc::query_description(node, cfg, DESCRIBE_TIMEOUT)? {
            self.description = Some(d);
        }
        let known = self.knows(pool_hash);
        self.asked = (!known).then(|| (pool_hash, Instant::now()));
        Ok(known)
    }

    /// Whether the names of pool `pool_hash` are known.
    pub fn knows(&self, pool_hash: u64) -> bool {
        self.description.is_some_and(|d| d.pool_hash == pool_hash)
    }

    /// The latest description received.
    pub fn description(&self) -> Option<&Description> {
        self.description.as_ref()
    }

    /// The name of pool index `i` of pool `pool_hash` (`#i` if unknown).
    pub fn name(&self, i: u8, pool_hash: u64) -> String {
        match &self.description {
            Some(d) if d.pool_hash == pool_hash && (i as u32) < d.n_tasks => {
                revctl::description::field_text(&d.tasks[i as usize])
            }
            _ => format!("#{i}"),
        }
    }

    /// Names of a list of indices.
    pub fn names(&self, active: &[u8], pool_hash: u64) -> Vec<String> {
        active.iter().map(|&i| self.name(i, pool_hash)).collect()
    }

    /// Size of the known pool (0 before any description).
    pub fn len(&self) -> usize {
        self.description.map_or(0, |d| d.n_tasks as usize)
    }
}
