//! `revctl-bench echo`: the transport floor's far end. Receives joint states
//! as revctld does (same services, subscriber buffer, wake-up mode and
//! loop shape) and sends each straight back on the echo service (loan +
//! write + send, then notify, as revctld publishes a hypothesis), with no
//! engine in between. Stops on SIGINT/SIGTERM.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use revctl::config::Wake;

use revctl::ipc::{self, Ctx, JointStatePublisher, JointStateSubscriber};

/// Longest sleep of the event loop (as revctld's).
const TICK: Duration = Duration::from_millis(10);

/// Runs the echo with the daemon configuration at `config`, echoing to `service`.
pub fn run(config: &Path, service: &str) -> Result<()> {
    ipc::init_iceoryx_log();
    let (cfg, _) = ipc::load_config(Some(config))?;
    let mut ecfg = cfg.clone();
    ecfg.services.joint_state = service.to_owned();
    let (node, _) = ipc::node("revctl-bench-echo")?;
    let s = &cfg.services.joint_state;
    let subscriber: JointStateSubscriber = ipc::joint_state_service(&node, &cfg)?
        .subscriber_builder()
        .buffer_size(cfg.capacities.subscriber_buffer)
        .create()
        .ctx(|| format!("service '{s}': creating the subscriber"))?;
    let listener = ipc::event_service(&node, &cfg, s)?
        .listener_builder()
        .create()
        .ctx(|| format!("service '{s}' (event): creating the listener"))?;
    let publisher: JointStatePublisher = ipc::joint_state_service(&node, &ecfg)?
        .publisher_builder()
        .create()
        .ctx(|| format!("service '{service}': creating the publisher"))?;
    let notifier = ipc::event_service(&node, &ecfg, service)?
        .notifier_builder()
        .create()
        .ctx(|| format!("service '{service}' (event): creating the notifier"))?;
    let echo = || -> Result<usize> {
        let mut n = 0;
        while n < cfg.capacities.subscriber_buffer {
            let Some(sample) = subscriber
                .receive()
                .ctx(|| format!("service '{s}': receiving"))?
            else {
                break;
            };
            let js = *sample.payload();
            drop(sample);
            n += 1;
            publisher
                .loan_uninit()
                .ctx(|| format!("service '{service}': loaning"))?
                .write_payload(js)
                .send()
                .ctx(|| format!("service '{service}': sending"))?;
            notifier
                .notify()
                .ctx(|| format!("service '{service}' (event): notifying"))?;
        }
        Ok(n)
    };
    match cfg.wake {
        Wake::Event => {
            let waitset = ipc::waitset()?;
            let guard = waitset
                .attach_notification(&listener)
                .ctx(|| "attaching the listener".into())?;
            loop {
                if ipc::wait_for_notification(&waitset, &guard, &listener, TICK)?.is_some() {
                    break;
                }
                echo()?;
            }
        }
        Wake::Spin => {
            let mut idle = 0u32;
            loop {
                if echo()? == 0 {
                    idle = idle.wrapping_add(1);
                    std::hint::spin_loop();
                } else {
                    idle = 0;
                }
                if idle % 1024 == 1 && node.wait(Duration::ZERO).is_err() {
                    break;
                }
            }
        }
    }
    Ok(())
}
