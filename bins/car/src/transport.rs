//! iceoryx2 shared memory between the loop and the bridge: the loop's [`Plant`] ([`CarLink`])
//! and the bridge's side ([`BridgeLink`]).
//!
//! Two publish-subscribe services, `<prefix>/state` ([`StateMsg`]) and `<prefix>/command`
//! ([`CommandMsg`]), each keeping only the newest sample for its reader (buffer 1, overwriting:
//! gaps in `seq` count the lost ones). Messages are written in place in loaned shared memory.
//!
//! A killed peer is not reported by iceoryx2 on its own: when a reader's samples stop, it lists
//! the nodes, removes the resources of dead ones (`NodeState::Dead` →
//! `try_remove_stale_resources`) and then sees the service without a publisher: the error is
//! then [`TransportError::Disconnected`] instead of [`TransportError::Stale`]. A restarted peer
//! reconnects on its own.
//!
//! One of each, whatever the environment: the exclusion follows the services themselves, not a
//! lock file. A loop creates its command publisher and then refuses to start when the command
//! service has another publisher (another loop on the prefix); a bridge refuses to start when the
//! state service already has a publisher (another bridge). Dead nodes are removed first, so a
//! killed loop or bridge never blocks its restart. While running, the loop reads a second state
//! publisher, or a sample from a publisher other than the one it has been reading, as
//! [`TransportError::MultipleSources`].

use core::time::Duration;

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSub;
use kfc_core::{Command, Measurement, Plant, TransportError};

use crate::clock::monotonic_ns;
use crate::wire::{CommandMsg, StateMsg, WIRE_VERSION};

/// Error setting the transport up (at start only; running errors are [`TransportError`]s).
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {what}: {detail}")]
pub struct SetupError {
    /// What was being set up.
    pub what: String,
    /// The iceoryx2 error.
    pub detail: String,
}

fn setup<E: core::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> SetupError {
    let what = what.into();
    move |e| SetupError { what, detail: format!("{e:?}") }
}

/// Loans a sample of `publ`, writes `msg` in place and sends it; a failure is counted in `stats`.
///
/// # Errors
/// [`TransportError::Other`] when no sample can be loaned, `Disconnected` when sending fails.
fn send<T: core::fmt::Debug + ZeroCopySend>(
    publ: &Publisher<ipc::Service, T, ()>,
    msg: T,
    stats: &mut LinkStats,
) -> Result<(), TransportError> {
    let sent = match publ.loan_uninit() {
        Ok(sample) => sample.write_payload(msg).send().map(|_| ()).map_err(|_| TransportError::Disconnected),
        Err(_) => Err(TransportError::Other),
    };
    if sent.is_err() {
        stats.send_errors += 1;
    }
    sent
}

/// How often a reader whose samples stopped looks for dead peers, ns.
const PEER_CHECK_NS: u64 = 20_000_000;

/// A node with both services open, and the process's SIGINT/SIGTERM flag.
pub struct Services {
    node: Node<ipc::Service>,
    state: PubSub<ipc::Service, StateMsg, ()>,
    command: PubSub<ipc::Service, CommandMsg, ()>,
    prefix: String,
    terminate: bool,
}

impl Services {
    /// Create the node `node_name` and open (or create) `<prefix>/state` and `<prefix>/command`.
    /// SIGINT and SIGTERM are caught from here on (see [`Self::termination_requested`]).
    ///
    /// # Errors
    /// [`SetupError`] for a bad name or when iceoryx2 cannot create its resources.
    pub fn open(prefix: &str, node_name: &str) -> Result<Self, SetupError> {
        iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
        let name: NodeName = node_name.try_into().map_err(setup(format!("node name `{node_name}`")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(setup("create node"))?;
        // Installs the signal handler now rather than at the first wait.
        let terminate = node.wait(Duration::ZERO).is_err();
        let state_name = format!("{prefix}/state");
        let command_name = format!("{prefix}/command");
        let state = node
            .service_builder(&state_name.as_str().try_into().map_err(setup(format!("service name `{state_name}`")))?)
            .publish_subscribe::<StateMsg>()
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .max_publishers(2)
            .max_subscribers(4)
            .max_nodes(8)
            .open_or_create()
            .map_err(setup(format!("service `{state_name}`")))?;
        let command = node
            .service_builder(
                &command_name.as_str().try_into().map_err(setup(format!("service name `{command_name}`")))?,
            )
            .publish_subscribe::<CommandMsg>()
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .max_publishers(2)
            .max_subscribers(4)
            .max_nodes(8)
            .open_or_create()
            .map_err(setup(format!("service `{command_name}`")))?;
        Ok(Self { node, state, command, prefix: prefix.to_string(), terminate })
    }

    /// True once SIGINT or SIGTERM arrived (sticky).
    pub fn termination_requested(&mut self) -> bool {
        if !self.terminate {
            self.terminate = self.node.wait(Duration::ZERO).is_err();
        }
        self.terminate
    }

    /// Remove the resources of dead nodes (a killed peer); returns how many were removed.
    pub fn clean_dead_nodes(&self) -> usize {
        let mut removed = 0;
        let _ = Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = state
                && view.try_remove_stale_resources().is_ok()
            {
                removed += 1;
            }
            CallbackProgression::Continue
        });
        removed
    }

    /// The loop's end: subscriber to states, publisher of commands.
    ///
    /// # Errors
    /// [`SetupError`] when iceoryx2 cannot create the ports.
    ///
    /// One loop per prefix: after removing dead nodes it creates its command publisher and
    /// refuses to start when the command service has another one (a second loop), before any
    /// command is sent.
    ///
    /// # Errors
    /// [`SetupError`] when another loop publishes commands on the prefix, or iceoryx2 cannot
    /// create the ports.
    pub fn car_link(self, stale_after_s: f64, use_sender_stamp: bool) -> Result<CarLink, SetupError> {
        self.clean_dead_nodes();
        let others = self.command.dynamic_config().number_of_publishers();
        if others > 0 {
            return Err(self.in_use("command", others, "loop"));
        }
        let publ = self.command.publisher_builder().create().map_err(setup("command publisher"))?;
        let publishers = self.command.dynamic_config().number_of_publishers();
        if publishers > 1 {
            return Err(self.in_use("command", publishers - 1, "loop"));
        }
        let sub = self.state.subscriber_builder().buffer_size(1).create().map_err(setup("state subscriber"))?;
        Ok(CarLink {
            sub,
            publ,
            last: None,
            source: None,
            last_rx_ns: 0,
            last_check_ns: 0,
            cmd_seq: 0,
            stale_after_ns: (stale_after_s.max(0.0) * 1e9) as u64,
            use_sender_stamp,
            stats: LinkStats::default(),
            services: self,
        })
    }

    /// The bridge's end: subscriber to commands, publisher of states.
    ///
    /// # Errors
    /// [`SetupError`] when iceoryx2 cannot create the ports.
    ///
    /// A bridge refuses to start on a prefix whose state service already has a live publisher
    /// (two bridges would interleave two cars' states).
    ///
    /// # Errors
    /// [`SetupError`] when another state publisher is there, or iceoryx2 cannot create the ports.
    pub fn bridge_link(self) -> Result<BridgeLink, SetupError> {
        self.clean_dead_nodes();
        let others = self.state.dynamic_config().number_of_publishers();
        if others > 0 {
            return Err(self.in_use("state", others, "bridge"));
        }
        let link = self.bridge_link_unchecked()?;
        let publishers = link.services.state.dynamic_config().number_of_publishers();
        if publishers > 1 {
            return Err(link.services.in_use("state", publishers - 1, "bridge"));
        }
        Ok(link)
    }

    /// [`Self::bridge_link`] without the one-bridge check: for fault injection (a second state
    /// source on purpose) only.
    ///
    /// # Errors
    /// [`SetupError`] when iceoryx2 cannot create the ports.
    pub fn bridge_link_unchecked(self) -> Result<BridgeLink, SetupError> {
        let sub = self.command.subscriber_builder().buffer_size(1).create().map_err(setup("command subscriber"))?;
        let publ = self.state.publisher_builder().create().map_err(setup("state publisher"))?;
        Ok(BridgeLink { sub, publ, seq: 0, last_check_ns: 0, stats: LinkStats::default(), services: self })
    }

    /// The refusal when `others` publishers already serve `<prefix>/<service>`, with their
    /// processes' pids.
    fn in_use(&self, service: &str, others: usize, role: &str) -> SetupError {
        let (what, hint) = match role {
            "loop" => ("another kfc-car loop", "stop it or choose another [transport] prefix"),
            _ => ("another bridge", "stop it, or give this bridge another [transport] prefix"),
        };
        let me = std::process::id();
        let mut pids = Vec::new();
        let mut note = |d: &iceoryx2::service::dynamic_config::publish_subscribe::PublisherDetails| {
            if let Ok(pid) = d.node_id.pid::<ipc::Service>()
                && u32::try_from(pid.value()).ok() != Some(me)
            {
                pids.push(pid.value().to_string());
            }
            CallbackProgression::Continue
        };
        match service {
            "state" => self.state.dynamic_config().list_publishers(&mut note),
            _ => self.command.dynamic_config().list_publishers(&mut note),
        }
        let by = if pids.is_empty() { String::new() } else { format!(", pid {}", pids.join(", ")) };
        SetupError {
            what: format!("prefix `{}`", self.prefix),
            detail: format!(
                "{what} already publishes on `{}/{service}` ({others} other publisher(s){by}): {hint}",
                self.prefix
            ),
        }
    }
}

/// Counters of a link.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Messages received.
    pub received: u64,
    /// Messages lost between two received ones (gaps in `seq`).
    pub seq_gaps: u64,
    /// Messages ignored for a wrong `version`.
    pub bad_version: u64,
    /// Dead nodes whose resources this side removed.
    pub dead_nodes_removed: u64,
    /// Messages that could not be sent.
    pub send_errors: u64,
    /// Reads refused because more than one publisher served the state service.
    pub multiple_sources: u64,
    /// Times the state publisher changed (a restarted bridge, or a second source).
    pub source_changes: u64,
}

/// The car as the loop sees it over iceoryx2: implements [`Plant`] for [`kfc_core::tick`].
pub struct CarLink {
    services: Services,
    sub: Subscriber<ipc::Service, StateMsg, ()>,
    publ: Publisher<ipc::Service, CommandMsg, ()>,
    last: Option<(Measurement, StateMsg)>,
    /// The publisher the newest state came from.
    source: Option<UniquePublisherId>,
    last_rx_ns: u64,
    last_check_ns: u64,
    cmd_seq: u64,
    stale_after_ns: u64,
    use_sender_stamp: bool,
    /// Counters.
    pub stats: LinkStats,
}

impl CarLink {
    /// The services (signal flag, dead-node cleanup).
    pub fn services(&mut self) -> &mut Services {
        &mut self.services
    }

    /// The newest state message received, if any.
    pub fn last_message(&self) -> Option<StateMsg> {
        self.last.map(|(_, m)| m)
    }

    /// When the newest state arrived, `CLOCK_MONOTONIC` ns (0: never).
    pub fn last_rx_ns(&self) -> u64 {
        self.last_rx_ns
    }

    /// Look for a dead bridge at most every 20 ms: `Disconnected` when the state service has no
    /// publisher (after removing dead ones).
    fn check_peer(&mut self, now: u64) -> Result<(), TransportError> {
        if now.saturating_sub(self.last_check_ns) < PEER_CHECK_NS {
            return Ok(());
        }
        self.last_check_ns = now;
        self.stats.dead_nodes_removed += self.services.clean_dead_nodes() as u64;
        if self.services.state.dynamic_config().number_of_publishers() == 0 {
            return Err(TransportError::Disconnected);
        }
        Ok(())
    }
}

impl Plant for CarLink {
    /// The newest state: drains the subscriber, keeps the last valid message. The measurement's
    /// stamp is the sender's `stamp_ns` (same `CLOCK_MONOTONIC`) or, with
    /// `use_sender_stamp = false`, the time it was received; the tick judges its age.
    ///
    /// More than one publisher on the state service, or a sample from another publisher than
    /// the last one (this read only), is [`TransportError::MultipleSources`].
    fn read_state(&mut self) -> Result<Measurement, TransportError> {
        let now = monotonic_ns();
        let mut newest = None;
        let mut switched = false;
        loop {
            match self.sub.receive() {
                Ok(Some(sample)) => {
                    let from = sample.header().publisher_id();
                    if self.source.is_some_and(|s| s != from) {
                        switched = true;
                        self.stats.source_changes += 1;
                    }
                    self.source = Some(from);
                    newest = Some(*sample.payload());
                }
                Ok(None) => break,
                Err(_) => return Err(TransportError::Other),
            }
        }
        if self.services.state.dynamic_config().number_of_publishers() > 1 {
            // A killed bridge's publisher stays until its node is found dead: look for it.
            self.stats.multiple_sources += 1;
            self.check_peer(now)?;
            if self.services.state.dynamic_config().number_of_publishers() > 1 {
                return Err(TransportError::MultipleSources);
            }
        }
        if let Some(msg) = newest {
            if msg.version == WIRE_VERSION {
                if let Some((_, prev)) = self.last
                    && msg.seq > prev.seq
                {
                    self.stats.seq_gaps += msg.seq - prev.seq - 1;
                }
                self.stats.received += 1;
                let stamp_ns = if self.use_sender_stamp { msg.stamp_ns } else { now };
                let m = Measurement { state: msg.state(), stamp_s: stamp_ns as f64 * 1e-9, seq: msg.seq };
                self.last = Some((m, msg));
                self.last_rx_ns = now;
            } else {
                self.stats.bad_version += 1;
            }
        }
        if switched {
            self.stats.multiple_sources += 1;
            return Err(TransportError::MultipleSources);
        }
        match self.last {
            None => {
                self.check_peer(now)?;
                Err(TransportError::Stale)
            }
            Some((m, _)) => {
                if now.saturating_sub(self.last_rx_ns) > self.stale_after_ns {
                    self.check_peer(now)?;
                }
                Ok(m)
            }
        }
    }

    /// Loans a sample, writes the command in place, sends it.
    fn write_command(&mut self, command: &Command) -> Result<(), TransportError> {
        self.cmd_seq += 1;
        send(&self.publ, CommandMsg::new(command, self.cmd_seq, monotonic_ns()), &mut self.stats)
    }
}

/// The bridge's end of the link.
pub struct BridgeLink {
    services: Services,
    sub: Subscriber<ipc::Service, CommandMsg, ()>,
    publ: Publisher<ipc::Service, StateMsg, ()>,
    seq: u64,
    last_check_ns: u64,
    /// Counters.
    pub stats: LinkStats,
}

impl BridgeLink {
    /// The services (signal flag, dead-node cleanup).
    pub fn services(&mut self) -> &mut Services {
        &mut self.services
    }

    /// Publish `msg` with the next `seq` (its own `seq` and `version` are overwritten).
    ///
    /// # Errors
    /// [`TransportError::Other`] when no sample can be loaned, `Disconnected` when sending fails.
    pub fn publish(&mut self, msg: &StateMsg) -> Result<(), TransportError> {
        self.seq += 1;
        send(&self.publ, StateMsg { version: WIRE_VERSION, seq: self.seq, ..*msg }, &mut self.stats)
    }

    /// Publish `msg` exactly as given, its `seq` and `version` included (for fault injection:
    /// a repeated `seq`, a wrong version). The link's own numbering is not advanced.
    ///
    /// # Errors
    /// As [`Self::publish`].
    pub fn publish_raw(&mut self, msg: &StateMsg) -> Result<(), TransportError> {
        send(&self.publ, *msg, &mut self.stats)
    }

    /// The newest command received since the last call, if any (wrong versions are dropped).
    ///
    /// # Errors
    /// [`TransportError::Other`] when the subscriber fails.
    pub fn receive(&mut self) -> Result<Option<CommandMsg>, TransportError> {
        let mut newest = None;
        loop {
            match self.sub.receive() {
                Ok(Some(sample)) => newest = Some(*sample.payload()),
                Ok(None) => break,
                Err(_) => return Err(TransportError::Other),
            }
        }
        Ok(newest.filter(|m: &CommandMsg| {
            let ok = m.version == WIRE_VERSION;
            self.stats.received += u64::from(ok);
            self.stats.bad_version += u64::from(!ok);
            ok
        }))
    }

    /// Called while commands are missing: removes a dead loop's resources (at most every
    /// 20 ms) so a restarted loop connects cleanly. True when the command service has no
    /// publisher.
    pub fn peer_gone(&mut self) -> bool {
        let now = monotonic_ns();
        if now.saturating_sub(self.last_check_ns) >= PEER_CHECK_NS {
            self.last_check_ns = now;
            self.stats.dead_nodes_removed += self.services.clean_dead_nodes() as u64;
        }
        self.services.command.dynamic_config().number_of_publishers() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_published_by_the_bridge_reaches_the_loop_and_a_command_comes_back() {
        let prefix = format!("kfc-unit-{}", std::process::id());
        let mut bridge = Services::open(&prefix, "unit-bridge").unwrap().bridge_link().unwrap();
        let mut car = Services::open(&prefix, "unit-car").unwrap().car_link(0.05, true).unwrap();
        assert_eq!(car.read_state(), Err(TransportError::Stale));
        let msg = StateMsg { x_m: 1.5, stamp_ns: monotonic_ns(), ..StateMsg::default() };
        bridge.publish(&msg).unwrap();
        bridge.publish(&msg).unwrap();
        let m = car.read_state().unwrap();
        assert_eq!((m.state.x_m, m.seq), (1.5, 2));
        car.write_command(&Command::brake(0.2)).unwrap();
        let c = bridge.receive().unwrap().unwrap();
        assert_eq!(c.command(), Command::brake(0.2));
        assert!(!bridge.peer_gone());
    }
}
