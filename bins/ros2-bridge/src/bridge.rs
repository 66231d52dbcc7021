//! The bridge at run time: a DDS participant on the ROS 2 side, kfc-car's iceoryx2 link on the
//! other, one thread between them (RustDDS runs its own event thread).
//!
//! Each turn waits (`mio` poll) on the odometry readers and a `timerfd` set to the next look for
//! the loop's command (`Bridge::poll_timeout`, [`CommandSchedule`]): odometry is passed on the moment it arrives (the
//! newest of what came, judged by [`OdomConversion`], its stamp put on the loop's clock by
//! [`map_stamp`]); then the newest command of the loop, if one came, goes to `/drive` through
//! the watchdog ([`CommandWatch`]): when commands stop for `[transport] command_timeout_s` it
//! publishes speed 0 (steering held) once per control period until they return, and says so on
//! stderr.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use kfc_car::clock::monotonic_ns;
use kfc_car::config::{CarConfig, Ros2Reliability, dds_topic_name};
use kfc_car::transport::{BridgeLink, Services};
use kfc_stack::metrics::LatencyHistogram;
use kfc_stack::watchdog::CommandWatch;
use std::os::fd::{AsRawFd, OwnedFd};

use mio::unix::SourceFd;
use mio::{Events, Interest, Poll, Token};
use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::serialization::{CDRDeserializerAdapter, CDRSerializerAdapter};
use rustdds::{DomainParticipant, QosPolicies, QosPolicyBuilder, TopicKind};
use rustix::time::{Itimerspec, TimerfdClockId, TimerfdFlags, TimerfdTimerFlags, Timespec};
use serde::Serialize;

use crate::convert::{OdomConversion, Refusal, drive_of, map_stamp};
use crate::msg::{AckermannDriveStamped, DRIVE_TYPE, ODOMETRY_TYPE, Odometry};
use crate::schedule::CommandSchedule;

type OdomReader = DataReader<Odometry, CDRDeserializerAdapter<Odometry>>;
type DriveWriter = DataWriter<AckermannDriveStamped, CDRSerializerAdapter<AckermannDriveStamped>>;

const ODOM: Token = Token(1);
const TWIST: Token = Token(2);
const TIMER: Token = Token(3);
/// Samples taken from a reader per wake-up at most (the rest on the next turn).
const MAX_TAKE: usize = 256;
/// How often the SIGINT/SIGTERM flag is looked at, ns.
const SIGNAL_CHECK_NS: u64 = 10_000_000;
/// How often the bridge looks for a command before the first one and while its watchdog holds
/// the car, ns (it publishes speed 0 once per control period then).
pub const IDLE_POLL_NS: u64 = 5_000_000;

/// Error setting the bridge up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// The config (a topic, the domain).
    #[error("{0}")]
    Config(String),
    /// RustDDS refused (a participant, a topic, a reader or writer).
    #[error("DDS: {what}: {detail}")]
    Dds {
        /// What was being created.
        what: &'static str,
        /// RustDDS's error.
        detail: String,
    },
    /// The operating system (the poll, the timer).
    #[error("{what}: {detail}")]
    System {
        /// What was being created.
        what: &'static str,
        /// The error.
        detail: String,
    },
    /// The iceoryx2 side.
    #[error(transparent)]
    Link(#[from] kfc_car::transport::SetupError),
}

fn dds<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> SetupError {
    move |e| SetupError::Dds { what, detail: format!("{e:?}") }
}

fn system<E: std::fmt::Display>(what: &'static str) -> impl FnOnce(E) -> SetupError {
    move |e| SetupError::System { what, detail: e.to_string() }
}

/// Counters and figures of a run (`--report-json`; the summary line on stderr).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    /// Seconds run.
    pub run_s: f64,
    /// The DDS domain.
    pub domain_id: u16,
    /// DDS topics: odometry, twist (if any), drive.
    pub topics: Vec<String>,
    /// Odometry messages received (decoded).
    pub odom_received: u64,
    /// Odometry messages that did not decode (malformed CDR), refused.
    pub odom_malformed: u64,
    /// Refused odometry by reason.
    pub refused_non_finite: u64,
    /// Refused: not a unit quaternion.
    pub refused_bad_quaternion: u64,
    /// Refused: wrong `header.frame_id`.
    pub refused_wrong_frame: u64,
    /// Refused: no fresh twist on `twist_topic`.
    pub refused_no_twist: u64,
    /// Older odometry of a batch that arrived together, dropped for the newest.
    pub odom_superseded: u64,
    /// States published to the loop.
    pub states_published: u64,
    /// The last state published: rear-axle `[x_m, y_m, theta_rad]` (none before the first).
    pub last_state: Option<[f64; 3]>,
    /// Twist messages received on `twist_topic`.
    pub twist_received: u64,
    /// Stamps ahead of this machine's wall clock (taken at arrival).
    pub future_stamps: u64,
    /// Unset stamps (taken at arrival).
    pub unstamped: u64,
    /// Age of the odometry stamps on arrival, µs (median, p99, max).
    pub stamp_age_us_median: f64,
    /// p99 of the stamp age, µs.
    pub stamp_age_us_p99: f64,
    /// Largest stamp age, µs.
    pub stamp_age_us_max: f64,
    /// From the loop's send (a command's `stamp_ns`) to its drive message written, µs (median,
    /// p99, max): how long a command waits in the bridge.
    pub command_wait_us_median: f64,
    /// p99 of the command wait, µs.
    pub command_wait_us_p99: f64,
    /// Longest command wait, µs.
    pub command_wait_us_max: f64,
    /// Commands received from the loop.
    pub commands_received: u64,
    /// The bridge's wake-ups (returns from its wait), all causes: each costs CPU, so fewer is
    /// better; about one per odometry message plus one per command when the looks for the
    /// commands find them at once.
    pub wakeups: u64,
    /// The schedule's estimate of the 90th percentile of the loop's send delay after its tick
    /// at the end, µs ([`CommandSchedule`]): the first look for a command waits this long
    /// after the loop's tick.
    pub command_send_delay_us_p90: f64,
    /// Drive messages published for the loop's commands.
    pub drives_published: u64,
    /// Drive messages of speed 0 published by the watchdog.
    pub watchdog_drives_published: u64,
    /// Watchdog episodes.
    pub watchdog_episodes: u64,
    /// Drive messages DDS refused to send.
    pub drive_send_errors: u64,
    /// States iceoryx2 refused to send.
    pub state_send_errors: u64,
}

/// The running bridge.
pub struct Bridge {
    _participant: DomainParticipant,
    odom: OdomReader,
    twist: Option<OdomReader>,
    drive: DriveWriter,
    poll: Poll,
    timer: OwnedFd,
    link: BridgeLink,
    conversion: OdomConversion,
    watch: CommandWatch,
    drive_frame: String,
    stale_after_ns: u64,
    period_ns: u64,
    poll_period: Duration,
    last_twist: Option<(Odometry, u64)>,
    schedule: CommandSchedule,
    ages: LatencyHistogram,
    command_waits: LatencyHistogram,
    /// A refusal's reason said on stderr already, by [`Refusal`] discriminant.
    noticed: [bool; Refusal::COUNT],
    noticed_malformed: bool,
    noticed_future: bool,
    noticed_old: bool,
    started_ns: u64,
    /// The counters so far.
    pub report: Report,
}

fn qos(reliability: Ros2Reliability, depth: u32) -> QosPolicies {
    let reliability = match reliability {
        Ros2Reliability::BestEffort => Reliability::BestEffort,
        Ros2Reliability::Reliable => Reliability::Reliable { max_blocking_time: rustdds::Duration::ZERO },
    };
    QosPolicyBuilder::new()
        .reliability(reliability)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: depth as i32 })
        .build()
}

fn wall_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

impl Bridge {
    /// Join domain `domain` (see [`kfc_car::config::Ros2Section::domain`]), subscribe and
    /// advertise the `[ros2]` topics and open the iceoryx2 link of `[transport] prefix` (refused
    /// when another bridge publishes there).
    ///
    /// # Errors
    /// [`SetupError`] naming what failed.
    pub fn new(config: &CarConfig, domain: u16) -> Result<Self, SetupError> {
        let r = &config.ros2;
        let topic =
            |name: &str| dds_topic_name(name).map_err(|e| SetupError::Config(format!("[ros2] topic {name:?}: {e}")));
        let (odom_name, drive_name) = (topic(&r.odom_topic)?, topic(&r.drive_topic)?);
        let twist_name = r.twist_topic.as_deref().map(topic).transpose()?;
        let link = Services::open(&config.transport.prefix, "kfc-ros2-bridge")?.bridge_link()?;
        let participant = DomainParticipant::new(domain).map_err(dds("domain participant"))?;
        let odom_qos = qos(r.odom_reliability, r.history_depth);
        let subscriber = participant.create_subscriber(&odom_qos).map_err(dds("subscriber"))?;
        let reader = |name: &str| -> Result<OdomReader, SetupError> {
            let t = participant
                .create_topic(name.to_owned(), ODOMETRY_TYPE.to_owned(), &odom_qos, TopicKind::NoKey)
                .map_err(dds("odometry topic"))?;
            subscriber
                .create_datareader_no_key_cdr::<Odometry>(&t, Some(odom_qos.clone()))
                .map_err(dds("odometry reader"))
        };
        let mut odom = reader(&odom_name)?;
        let mut twist = twist_name.as_deref().map(reader).transpose()?;
        let drive_qos = qos(r.drive_reliability, r.history_depth);
        let publisher = participant.create_publisher(&drive_qos).map_err(dds("publisher"))?;
        let drive_topic = participant
            .create_topic(drive_name.clone(), DRIVE_TYPE.to_owned(), &drive_qos, TopicKind::NoKey)
            .map_err(dds("drive topic"))?;
        let drive = publisher
            .create_datawriter_no_key_cdr::<AckermannDriveStamped>(&drive_topic, Some(drive_qos))
            .map_err(dds("drive writer"))?;
        let poll = Poll::new().map_err(system("poll"))?;
        // The wake-up between odometry: a CLOCK_MONOTONIC timerfd beside the readers (epoll's
        // own timeout has whole milliseconds only).
        let timer =
            rustix::time::timerfd_create(TimerfdClockId::Monotonic, TimerfdFlags::NONBLOCK | TimerfdFlags::CLOEXEC)
                .map_err(system("timerfd"))?;
        poll.registry()
            .register(&mut SourceFd(&timer.as_raw_fd()), TIMER, Interest::READABLE)
            .map_err(system("poll timer"))?;
        poll.registry().register(&mut odom, ODOM, Interest::READABLE).map_err(system("poll odometry"))?;
        if let Some(t) = twist.as_mut() {
            poll.registry().register(t, TWIST, Interest::READABLE).map_err(system("poll twist"))?;
        }
        let period_ns = (1e9 / config.controller.rate_hz) as u64;
        let mut topics = vec![odom_name];
        topics.extend(twist_name);
        topics.push(drive_name);
        Ok(Self {
            _participant: participant,
            odom,
            twist,
            drive,
            poll,
            timer,
            link,
            conversion: OdomConversion {
                pose_ahead_m: r.pose_ahead_m(config.stack.vehicle.lr_m),
                pose_frame: r.pose_frame.clone(),
            },
            watch: CommandWatch::new((config.transport.command_timeout_s * 1e9) as u64),
            drive_frame: r.drive_frame.clone(),
            stale_after_ns: (config.controller.stale_after_s * 1e9) as u64,
            period_ns,
            poll_period: Duration::from_secs_f64(r.poll_period_s),
            last_twist: None,
            schedule: CommandSchedule::new(period_ns),
            ages: LatencyHistogram::new(),
            command_waits: LatencyHistogram::new(),
            noticed: [false; Refusal::COUNT],
            noticed_malformed: false,
            noticed_future: false,
            noticed_old: false,
            started_ns: monotonic_ns(),
            report: Report { domain_id: domain, topics, ..Report::default() },
        })
    }

    /// Run until SIGINT/SIGTERM or `until_ns` (`CLOCK_MONOTONIC`); the report at the end.
    pub fn run(&mut self, until_ns: Option<u64>) -> Report {
        let mut events = Events::with_capacity(8);
        let mut last_signal_check = 0;
        let mut last_watchdog_drive = 0;
        let (mut odom_ready, mut twist_ready) = (true, true);
        loop {
            // Wake at the next look for a command (the timer) or on odometry, whichever first.
            let wake = monotonic_ns() + self.poll_timeout(monotonic_ns()).as_nanos() as u64;
            let at = Timespec { tv_sec: (wake / 1_000_000_000) as _, tv_nsec: (wake % 1_000_000_000) as _ };
            let spec = Itimerspec { it_interval: Timespec { tv_sec: 0, tv_nsec: 0 }, it_value: at };
            if rustix::time::timerfd_settime(&self.timer, TimerfdTimerFlags::ABSTIME, &spec).is_err() {
                std::thread::sleep(self.poll_period); // cannot happen with a valid fd: poll slowly
            }
            // An interrupted wait (a signal) is a turn like any other.
            let _ = self.poll.poll(&mut events, Some(Duration::from_nanos(IDLE_POLL_NS)));
            self.report.wakeups += 1;
            for e in &events {
                odom_ready |= e.token() == ODOM;
                twist_ready |= e.token() == TWIST;
                if e.token() == TIMER {
                    // Read the expiry so that the next one is a new edge (nothing to read: fine).
                    let mut buf = [0u8; 8];
                    let _ = rustix::io::read(&self.timer, &mut buf);
                }
            }
            let now = monotonic_ns();
            if now.saturating_sub(last_signal_check) >= SIGNAL_CHECK_NS {
                last_signal_check = now;
                if self.link.services().termination_requested() || until_ns.is_some_and(|u| now >= u) {
                    break;
                }
            }
            if twist_ready {
                twist_ready = self.take_twist();
            }
            if odom_ready {
                odom_ready = self.take_odometry();
            }
            let received = self.link.receive().ok().flatten();
            let command = received.map(|m| m.command());
            let now = monotonic_ns();
            if let Some(notice) = self.watch.poll(command, now) {
                eprintln!("kfc-ros2-bridge: {notice} (speed 0 on /drive until commands return)");
            }
            if let Some(m) = received {
                self.schedule.command(m.stamp_ns, now);
                self.publish_drive(false);
                self.command_waits.record(monotonic_ns().saturating_sub(m.stamp_ns));
            } else if self.watch.tripped {
                self.schedule.lose_grid();
                if now.saturating_sub(last_watchdog_drive) >= self.period_ns {
                    last_watchdog_drive = now;
                    self.publish_drive(true);
                }
                self.link.peer_gone();
            }
        }
        self.finish()
    }

    /// How long the next wait on the odometry may last at `now`: odometry wakes it at once
    /// whenever it arrives; the loop's commands, which iceoryx2 does not signal, are looked for
    /// from the time [`CommandSchedule`] predicts the next one (the loop's next tick plus the
    /// 90th percentile of its send delay) every `[ros2] poll_period_s` until it comes. Before
    /// the first command and while the watchdog holds the car the bridge looks every
    /// [`IDLE_POLL_NS`]; never past the watchdog's deadline. Each wake-up costs about 25 µs of
    /// CPU here (the kernel's switch, measured with `perf`), so the waits are as long as the
    /// commands allow.
    fn poll_timeout(&self, now: u64) -> Duration {
        let fast = self.poll_period.as_nanos() as u64;
        let wait = match (self.watch.last_rx_ns, self.schedule.next_look_ns()) {
            (Some(rx), Some(look)) if !self.watch.tripped => {
                let watchdog = (rx + self.watch.timeout_ns).saturating_sub(now);
                let to_look = look.saturating_sub(now);
                if to_look > 0 { to_look } else { fast }.min(watchdog.max(fast))
            }
            _ => IDLE_POLL_NS,
        };
        Duration::from_nanos(wait)
    }

    fn publish_drive(&mut self, watchdog: bool) {
        let msg = drive_of(&self.watch.applied, wall_ns(), &self.drive_frame);
        match self.drive.write(msg, None) {
            Ok(()) if watchdog => self.report.watchdog_drives_published += 1,
            Ok(()) => self.report.drives_published += 1,
            Err(_) => self.report.drive_send_errors += 1,
        }
    }

    /// Take what arrived on the twist topic; true when samples may be left (taken next turn).
    fn take_twist(&mut self) -> bool {
        let Some(reader) = self.twist.as_mut() else { return false };
        for _ in 0..MAX_TAKE {
            match reader.take_next_sample() {
                Ok(Some(s)) => {
                    self.report.twist_received += 1;
                    self.last_twist = Some((s.into_value(), monotonic_ns()));
                }
                Ok(None) => return false,
                Err(_) => self.report.odom_malformed += 1,
            }
        }
        true
    }

    /// Take what arrived on the odometry topic and pass the newest on; true when samples may
    /// be left (taken next turn).
    fn take_odometry(&mut self) -> bool {
        let mut newest = None;
        let mut left = true;
        for _ in 0..MAX_TAKE {
            match self.odom.take_next_sample() {
                Ok(Some(s)) => {
                    self.report.odom_received += 1;
                    self.report.odom_superseded += u64::from(newest.is_some());
                    newest = Some(s.into_value());
                }
                Ok(None) => {
                    left = false;
                    break;
                }
                Err(e) => {
                    self.report.odom_malformed += 1;
                    if !std::mem::replace(&mut self.noticed_malformed, true) {
                        eprintln!(
                            "kfc-ros2-bridge: refused odometry that does not decode: {e} (counted; first of its kind)"
                        );
                    }
                }
            }
        }
        if let Some(odom) = newest {
            self.forward(&odom);
        }
        left
    }

    fn forward(&mut self, odom: &Odometry) {
        let (wall, mono) = (wall_ns(), monotonic_ns());
        let mapped = map_stamp(&odom.header.stamp, wall, mono);
        self.report.future_stamps += u64::from(mapped.future);
        self.report.unstamped += u64::from(mapped.unstamped);
        if mapped.future && !std::mem::replace(&mut self.noticed_future, true) {
            eprintln!(
                "kfc-ros2-bridge: odometry stamped ahead of this machine's clock: taken at its arrival (is the sender's \
                 clock synchronised with this one?)"
            );
        }
        self.ages.record(mapped.age_ns);
        if mapped.age_ns > self.stale_after_ns && !std::mem::replace(&mut self.noticed_old, true) {
            eprintln!(
                "kfc-ros2-bridge: odometry {:.1} ms old by its stamp on arrival, older than [controller] stale_after_s: \
                 the loop brakes on it (is the sender's clock synchronised with this one?)",
                mapped.age_ns as f64 * 1e-6
            );
        }
        let twist = match (&self.twist, &self.last_twist) {
            (None, _) => Ok(None),
            (Some(_), Some((t, at))) if mono.saturating_sub(*at) <= self.stale_after_ns => Ok(Some(t)),
            (Some(_), _) => Err(Refusal::NoTwist),
        };
        let state = twist.and_then(|t| self.conversion.state(odom, t, mapped.stamp_ns));
        match state {
            Ok(s) => match self.link.publish(&s) {
                Ok(()) => {
                    self.report.states_published += 1;
                    self.report.last_state = Some([s.x_m, s.y_m, s.theta_rad]);
                }
                Err(_) => self.report.state_send_errors += 1,
            },
            Err(why) => self.refuse(why),
        }
    }

    fn refuse(&mut self, why: Refusal) {
        let r = &mut self.report;
        match why {
            Refusal::NonFinite => r.refused_non_finite += 1,
            Refusal::BadQuaternion => r.refused_bad_quaternion += 1,
            Refusal::WrongFrame => r.refused_wrong_frame += 1,
            Refusal::NoTwist => r.refused_no_twist += 1,
        }
        if !std::mem::replace(&mut self.noticed[why as usize], true) {
            eprintln!(
                "kfc-ros2-bridge: refused odometry with {} (not passed on: the loop brakes on stale state; counted, \
                 first of its kind)",
                why.describe()
            );
        }
    }

    fn finish(&mut self) -> Report {
        let r = &mut self.report;
        r.run_s = monotonic_ns().saturating_sub(self.started_ns) as f64 * 1e-9;
        r.commands_received = self.watch.received;
        r.command_send_delay_us_p90 = self.schedule.delay_quantile_ns() * 1e-3;
        r.watchdog_episodes = self.watch.episodes;
        r.stamp_age_us_median = self.ages.quantile_ns(0.5) * 1e-3;
        r.stamp_age_us_p99 = self.ages.quantile_ns(0.99) * 1e-3;
        r.stamp_age_us_max = self.ages.max_ns() as f64 * 1e-3;
        r.command_wait_us_median = self.command_waits.quantile_ns(0.5) * 1e-3;
        r.command_wait_us_p99 = self.command_waits.quantile_ns(0.99) * 1e-3;
        r.command_wait_us_max = self.command_waits.max_ns() as f64 * 1e-3;
        r.clone()
    }
}
