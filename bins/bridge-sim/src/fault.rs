//! Fault injection for `kfc-bridge-sim`: `--fault KIND[=VALUE][@T0..T1]` corrupts what the
//! bridge publishes on `<prefix>/state` for `[T0, T1)`, so that the loop's state monitor can be
//! tried against the states a real localisation stack produces on a bad day.
//!
//! # The spec
//!
//! `KIND[=VALUE][@T0..T1]`: the fault `KIND` (with its value, for the kinds that take one) from
//! `T0` to `T1` seconds (decimal numbers, `T0 < T1`), counted from the first command the bridge
//! receives (the loop's start: before any command no fault is active, so the loop always gets its
//! first state). `@T0..` lasts to the end of the run; without `@` the fault lasts the whole run.
//! `--fault` may be given several times; faults that overlap apply in the order given.
//!
//! | kind | what the bridge publishes during the window | the loop should see |
//! | --- | --- | --- |
//! | `future-once` | one state stamped 10 s ahead, then nothing (the bridge stays alive) | `future_stamp` |
//! | `frozen` | the last state again, same `seq` and pose, with a fresh `stamp_ns` | `stale` |
//! | `frozen-pose` | `seq` advances, stamps fresh, pose, speed, yaw rate and steering frozen | `stale` |
//! | `second-source` | a second publisher in the same process: another car 3 m to the side (x + 3 m), its own `seq`, half a period after each state | `two_sources` |
//! | `jump` | x, y + 10⁶ m | `jump` |
//! | `offset` | x + 2 m (a relocalisation) | `jump`, then accepted |
//! | `speed` | v = 1000 m/s | `speed` |
//! | `speed-step` | v + 5 m/s (within the vehicle's range, faster than it can accelerate) | nothing: the monitor does not judge speed changes (a spinning car flips its forward speed within 10 ms) |
//! | `nan[=FIELD]` | FIELD (`x` default, `y`, `theta`, `v`) = NaN | `non_finite` |
//! | `inf[=FIELD]` | FIELD (`x` default, `y`, `theta`, `v`) = +∞ | `non_finite` |
//! | `heading-flip` | θ + π | `yaw_rate` |
//! | `future` | every state stamped 10 s ahead (pose fine) | `future_stamp` |
//! | `old` | every state stamped 1 s in the past | `stale` |
//! | `stamp-max` | `stamp_ns` = `u64::MAX` | `future_stamp` |
//! | `stamp-zero` | `stamp_ns` = 0 (a clock that never started) | `stale` |
//! | `bad-version` | `version` = 2 (a bridge of another wire version) | `stale` |
//! | `silence` | nothing (the publisher stays) | `stale` |
//! | `rate=HZ` | states at HZ (0 < HZ ≤ 1000) instead of `[transport] state_rate_hz` | `stale` when HZ is low |
//! | `seq-reset` | `seq` counted from 1 again from T0 (a restarted localisation behind the same publisher); from T1 the original count goes on | nothing: not a fault |
//! | `restart` | at T0 the state publisher is replaced by a new one (a restarted bridge, `seq` from 1); T1 only ends the episode | `two_sources` while it changes |
//!
//! Only the published state is corrupted: the simulated car itself moves as commanded throughout.
//! A window's start takes effect at the first state publication at or after `T0`: the bridge
//! makes the change (a second or a new publisher, if the fault adds one), prints a line, and
//! sends the first faulty state; its end likewise, so the printed instants bracket what the
//! loop receives. [`Injector`] holds the windows and turns
//! each clean state into what is published; the bridge owns the publishers.

use core::fmt;
use core::str::FromStr;

use kfc_car::wire::{StateMsg, WIRE_VERSION};

/// How far ahead `future` and `future-once` stamp, ns (10 s).
pub const FUTURE_NS: u64 = 10_000_000_000;
/// How far back `old` stamps, ns (1 s).
pub const OLD_NS: u64 = 1_000_000_000;
/// The position error of `jump`, m (added to x and to y).
pub const JUMP_M: f64 = 1e6;
/// The relocalisation of `offset`, m (added to x).
pub const OFFSET_M: f64 = 2.0;
/// The speed `speed` publishes, m/s.
pub const ABSURD_SPEED_MPS: f64 = 1000.0;
/// The speed step of `speed-step`, m/s.
pub const SPEED_STEP_MPS: f64 = 5.0;
/// Where `second-source`'s other car is: x + this, m.
pub const SECOND_SOURCE_OFFSET_M: f64 = 3.0;
/// Highest `rate=HZ`: the bridge steps its plant at 1 kHz.
pub const MAX_RATE_HZ: f64 = 1000.0;

/// A state field that `nan` and `inf` overwrite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// `x_m`.
    X,
    /// `y_m`.
    Y,
    /// `theta_rad`.
    Theta,
    /// `v_mps`.
    V,
}

impl Field {
    fn name(self) -> &'static str {
        match self {
            Self::X => "x",
            Self::Y => "y",
            Self::Theta => "theta",
            Self::V => "v",
        }
    }

    fn set(self, msg: &mut StateMsg, value: f64) {
        match self {
            Self::X => msg.x_m = value,
            Self::Y => msg.y_m = value,
            Self::Theta => msg.theta_rad = value,
            Self::V => msg.v_mps = value,
        }
    }
}

/// One kind of fault (the table in the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FaultKind {
    /// One state stamped [`FUTURE_NS`] ahead, then none.
    FutureOnce,
    /// The last state again (same `seq`, same pose), freshly stamped.
    Frozen,
    /// `seq` advances, stamps fresh, the rest frozen.
    FrozenPose,
    /// A second publisher with another car's states.
    SecondSource,
    /// x, y + [`JUMP_M`].
    Jump,
    /// x + [`OFFSET_M`].
    Offset,
    /// v = [`ABSURD_SPEED_MPS`].
    Speed,
    /// v + [`SPEED_STEP_MPS`].
    SpeedStep,
    /// The field is NaN.
    Nan(Field),
    /// The field is +∞.
    Inf(Field),
    /// θ + π.
    HeadingFlip,
    /// Stamps [`FUTURE_NS`] ahead.
    Future,
    /// Stamps [`OLD_NS`] in the past.
    Old,
    /// `stamp_ns` = `u64::MAX`.
    StampMax,
    /// `stamp_ns` = 0.
    StampZero,
    /// `version` = [`WIRE_VERSION`] + 1.
    BadVersion,
    /// Nothing published.
    Silence,
    /// States at this rate, Hz.
    Rate(f64),
    /// `seq` from 1 again.
    SeqReset,
    /// The publisher replaced by a new one.
    Restart,
}

/// The kinds by name, with whether they take a value: what `--fault` accepts.
pub const KINDS: &[&str] = &[
    "future-once",
    "frozen",
    "frozen-pose",
    "second-source",
    "jump",
    "offset",
    "speed",
    "speed-step",
    "nan[=FIELD]",
    "inf[=FIELD]",
    "heading-flip",
    "future",
    "old",
    "stamp-max",
    "stamp-zero",
    "bad-version",
    "silence",
    "rate=HZ",
    "seq-reset",
    "restart",
];

impl FaultKind {
    /// The kind's name as `--fault` spells it (without a value).
    pub fn name(&self) -> &'static str {
        match self {
            Self::FutureOnce => "future-once",
            Self::Frozen => "frozen",
            Self::FrozenPose => "frozen-pose",
            Self::SecondSource => "second-source",
            Self::Jump => "jump",
            Self::Offset => "offset",
            Self::Speed => "speed",
            Self::SpeedStep => "speed-step",
            Self::Nan(_) => "nan",
            Self::Inf(_) => "inf",
            Self::HeadingFlip => "heading-flip",
            Self::Future => "future",
            Self::Old => "old",
            Self::StampMax => "stamp-max",
            Self::StampZero => "stamp-zero",
            Self::BadVersion => "bad-version",
            Self::Silence => "silence",
            Self::Rate(_) => "rate",
            Self::SeqReset => "seq-reset",
            Self::Restart => "restart",
        }
    }

    fn parse(name: &str, value: Option<&str>) -> Result<Self, FaultSpecError> {
        let field = |v: Option<&str>| match v {
            None | Some("x") => Ok(Field::X),
            Some("y") => Ok(Field::Y),
            Some("theta") => Ok(Field::Theta),
            Some("v") => Ok(Field::V),
            Some(other) => Err(FaultSpecError::BadField(other.to_string())),
        };
        let kind = match name {
            "nan" => return Ok(Self::Nan(field(value)?)),
            "inf" => return Ok(Self::Inf(field(value)?)),
            "rate" => {
                let v = value.ok_or(FaultSpecError::MissingValue("rate", "rate=HZ, e.g. rate=20"))?;
                let hz: f64 = v.parse().map_err(|_| FaultSpecError::BadNumber("rate", v.to_string()))?;
                if !(hz.is_finite() && hz > 0.0 && hz <= MAX_RATE_HZ) {
                    return Err(FaultSpecError::RateOutOfRange(hz));
                }
                return Ok(Self::Rate(hz));
            }
            "future-once" => Self::FutureOnce,
            "frozen" => Self::Frozen,
            "frozen-pose" => Self::FrozenPose,
            "second-source" => Self::SecondSource,
            "jump" => Self::Jump,
            "offset" => Self::Offset,
            "speed" => Self::Speed,
            "speed-step" => Self::SpeedStep,
            "heading-flip" => Self::HeadingFlip,
            "future" => Self::Future,
            "old" => Self::Old,
            "stamp-max" => Self::StampMax,
            "stamp-zero" => Self::StampZero,
            "bad-version" => Self::BadVersion,
            "silence" => Self::Silence,
            "seq-reset" => Self::SeqReset,
            "restart" => Self::Restart,
            other => return Err(FaultSpecError::UnknownKind(other.to_string())),
        };
        match value {
            Some(v) => Err(FaultSpecError::UnexpectedValue(kind.name(), v.to_string())),
            None => Ok(kind),
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Nan(field) | Self::Inf(field) if *field != Field::X => write!(f, "{}={}", self.name(), field.name()),
            Self::Rate(hz) => write!(f, "rate={hz}"),
            _ => f.write_str(self.name()),
        }
    }
}

/// When a fault acts: `[start_s, end_s)` in seconds since the bridge's first command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    /// Start, s (≥ 0).
    pub start_s: f64,
    /// End, s (`f64::INFINITY`: to the end of the run).
    pub end_s: f64,
}

impl Window {
    /// The whole run.
    pub const ALWAYS: Self = Self { start_s: 0.0, end_s: f64::INFINITY };

    /// `t_s` is inside the window.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s
    }
}

/// One `--fault` argument.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultSpec {
    /// What.
    pub kind: FaultKind,
    /// When.
    pub window: Window,
}

/// A `--fault` argument that does not parse; the message names the problem (clap adds the flag
/// and the argument).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FaultSpecError {
    /// Nothing given.
    #[error("empty fault spec: expected KIND[=VALUE][@T0..T1], e.g. frozen@3..4 (kinds: {kinds})", kinds = KINDS.join(", "))]
    Empty,
    /// A kind nobody knows.
    #[error("unknown fault kind `{0}` (kinds: {kinds})", kinds = KINDS.join(", "))]
    UnknownKind(String),
    /// A kind that takes a value was given none.
    #[error("fault `{0}` needs a value: {1}")]
    MissingValue(&'static str, &'static str),
    /// A kind that takes no value was given one.
    #[error("fault `{0}` takes no value (got `={1}`)")]
    UnexpectedValue(&'static str, String),
    /// `nan=`/`inf=` with an unknown field.
    #[error("unknown state field `{0}` (fields: x, y, theta, v)")]
    BadField(String),
    /// A number that is not one.
    #[error("{0}: `{1}` is not a number")]
    BadNumber(&'static str, String),
    /// `rate=HZ` out of its range.
    #[error("rate={0}: must be in (0, 1000] Hz (the bridge steps its car at 1 kHz)")]
    RateOutOfRange(f64),
    /// The window is not `T0..T1` or `T0..`.
    #[error("window `@{0}`: expected @T0..T1 or @T0.. (seconds since the bridge's first command)")]
    BadWindow(String),
    /// A time negative or not finite.
    #[error("window `@{0}`: times must be finite and >= 0 s")]
    BadTime(String),
    /// `T1 <= T0`.
    #[error("window `@{0}`: the end must be after the start")]
    EmptyWindow(String),
}

impl FromStr for FaultSpec {
    type Err = FaultSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s.is_empty() {
            return Err(FaultSpecError::Empty);
        }
        let (what, window) = match s.split_once('@') {
            Some((what, w)) => (what, parse_window(w)?),
            None => (s, Window::ALWAYS),
        };
        let (name, value) = match what.split_once('=') {
            Some((n, v)) => (n, Some(v)),
            None => (what, None),
        };
        if name.is_empty() {
            return Err(FaultSpecError::Empty);
        }
        Ok(Self { kind: FaultKind::parse(name, value)?, window })
    }
}

fn parse_window(w: &str) -> Result<Window, FaultSpecError> {
    let Some((a, b)) = w.split_once("..") else { return Err(FaultSpecError::BadWindow(w.to_string())) };
    let time = |t: &str| -> Result<f64, FaultSpecError> {
        let v: f64 = t.trim().parse().map_err(|_| FaultSpecError::BadWindow(w.to_string()))?;
        if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(FaultSpecError::BadTime(w.to_string())) }
    };
    let start_s = time(a)?;
    let end_s = if b.trim().is_empty() { f64::INFINITY } else { time(b)? };
    if end_s <= start_s {
        return Err(FaultSpecError::EmptyWindow(w.to_string()));
    }
    Ok(Window { start_s, end_s })
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.kind)?;
        match (self.window.start_s, self.window.end_s) {
            (s, e) if s == 0.0 && e == f64::INFINITY => Ok(()),
            (s, e) if e == f64::INFINITY => write!(f, "@{s}.."),
            (s, e) => write!(f, "@{s}..{e}"),
        }
    }
}

/// A fault window opening or closing, for the bridge to print and to act on (`second-source`
/// and `restart` change the bridge's publishers).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Index of the fault in the order given.
    pub index: usize,
    /// The fault.
    pub spec: FaultSpec,
    /// `true`: the fault starts; `false`: it ends.
    pub start: bool,
    /// Seconds since the bridge's first command.
    pub t_s: f64,
    /// The last state published before the transition (`None`: none yet).
    pub last: Option<StateMsg>,
}

#[derive(Clone, Debug)]
struct Slot {
    spec: FaultSpec,
    on: bool,
    /// The last state published when the fault started (`frozen`, `frozen-pose`).
    snapshot: Option<StateMsg>,
    /// `future-once` sent its state.
    sent_once: bool,
    /// Bridge step index at the start (`rate`).
    start_step: u64,
}

/// The faults of a bridge run: windows on the bridge's clock, and what each does to a state.
///
/// Call [`Self::start_clock`] at the first command, [`Self::update`] at every step where the
/// bridge's normal schedule would publish, [`Self::publish_now`] to ask whether to publish on
/// this step, and [`Self::apply`] to turn the clean state into what is published (or nothing).
/// The injector numbers the states (`seq`) itself.
#[derive(Clone, Debug)]
pub struct Injector {
    slots: Vec<Slot>,
    origin_ns: Option<u64>,
    /// States published with a new `seq` since the start (or the last `restart`).
    count: u64,
    /// `seq-reset`: subtracted from `count` while it lasts.
    seq_base: u64,
    last: Option<StateMsg>,
}

impl Injector {
    /// An injector for `specs` (none: every state passes unchanged, numbered 1, 2, ...).
    pub fn new(specs: &[FaultSpec]) -> Self {
        let slots = specs
            .iter()
            .map(|&spec| Slot { spec, on: false, snapshot: None, sent_once: false, start_step: 0 })
            .collect();
        Self { slots, origin_ns: None, count: 0, seq_base: 0, last: None }
    }

    /// Start the fault clock at `now_ns` (the first command); later calls change nothing.
    pub fn start_clock(&mut self, now_ns: u64) {
        self.origin_ns.get_or_insert(now_ns);
    }

    /// Seconds since the first command at `now_ns` (`None` before it).
    pub fn t_s(&self, now_ns: u64) -> Option<f64> {
        self.origin_ns.map(|o| now_ns.saturating_sub(o) as f64 / 1e9)
    }

    /// Open and close the windows at `now_ns` (bridge step `step`); the changes are appended
    /// to `out` in the order the faults were given.
    pub fn update(&mut self, now_ns: u64, step: u64, out: &mut Vec<Transition>) {
        let Some(t_s) = self.t_s(now_ns) else { return };
        for (index, slot) in self.slots.iter_mut().enumerate() {
            let inside = slot.spec.window.contains(t_s);
            if inside == slot.on {
                continue;
            }
            slot.on = inside;
            out.push(Transition { index, spec: slot.spec, start: inside, t_s, last: self.last });
            if inside {
                slot.snapshot = self.last;
                slot.sent_once = false;
                slot.start_step = step;
            }
            match (slot.spec.kind, inside) {
                (FaultKind::SeqReset, true) => self.seq_base = self.count,
                (FaultKind::SeqReset, false) => self.seq_base = 0,
                (FaultKind::Restart, true) => {
                    self.count = 0;
                    self.seq_base = 0;
                }
                _ => {}
            }
        }
    }

    /// Whether a fault of `kind`'s name is active now.
    pub fn active(&self, name: &str) -> bool {
        self.slots.iter().any(|s| s.on && s.spec.kind.name() == name)
    }

    /// Whether to publish at bridge step `step`, when the normal schedule publishes every
    /// `every` steps: an active `rate=HZ` publishes every `round(1000 / HZ)` steps from its start
    /// instead.
    pub fn publish_now(&self, step: u64, every: u64) -> bool {
        let rate = self.slots.iter().find_map(|s| match s.spec.kind {
            FaultKind::Rate(hz) if s.on => Some((s.start_step, hz)),
            _ => None,
        });
        match rate {
            Some((start, hz)) => {
                let n = (MAX_RATE_HZ / hz).round().max(1.0) as u64;
                step.saturating_sub(start).is_multiple_of(n)
            }
            None => step.is_multiple_of(every.max(1)),
        }
    }

    /// The state to publish for the clean state `clean` (its `seq` and `version` are set here),
    /// or `None` to publish nothing.
    pub fn apply(&mut self, clean: &StateMsg) -> Option<StateMsg> {
        let mut msg = StateMsg { version: WIRE_VERSION, ..*clean };
        let mut new_seq = true;
        for slot in self.slots.iter_mut().filter(|s| s.on) {
            match slot.spec.kind {
                FaultKind::Silence => return None,
                FaultKind::FutureOnce => {
                    if slot.sent_once {
                        return None;
                    }
                    slot.sent_once = true;
                    msg.stamp_ns = msg.stamp_ns.saturating_add(FUTURE_NS);
                }
                FaultKind::Frozen => {
                    if let Some(s) = slot.snapshot {
                        msg = StateMsg { stamp_ns: msg.stamp_ns, ..s };
                        new_seq = false;
                    }
                }
                FaultKind::FrozenPose => {
                    if let Some(s) = slot.snapshot {
                        msg = StateMsg { version: msg.version, seq: msg.seq, stamp_ns: msg.stamp_ns, ..s };
                    }
                }
                FaultKind::Jump => {
                    msg.x_m += JUMP_M;
                    msg.y_m += JUMP_M;
                }
                FaultKind::Offset => msg.x_m += OFFSET_M,
                FaultKind::Speed => msg.v_mps = ABSURD_SPEED_MPS,
                FaultKind::SpeedStep => msg.v_mps += SPEED_STEP_MPS,
                FaultKind::Nan(field) => field.set(&mut msg, f64::NAN),
                FaultKind::Inf(field) => field.set(&mut msg, f64::INFINITY),
                FaultKind::HeadingFlip => msg.theta_rad += core::f64::consts::PI,
                FaultKind::Future => msg.stamp_ns = msg.stamp_ns.saturating_add(FUTURE_NS),
                FaultKind::Old => msg.stamp_ns = msg.stamp_ns.saturating_sub(OLD_NS),
                FaultKind::StampMax => msg.stamp_ns = u64::MAX,
                FaultKind::StampZero => msg.stamp_ns = 0,
                FaultKind::BadVersion => msg.version = WIRE_VERSION + 1,
                FaultKind::SecondSource | FaultKind::Rate(_) | FaultKind::SeqReset | FaultKind::Restart => {}
            }
        }
        if new_seq {
            self.count += 1;
            msg.seq = self.count - self.seq_base;
        }
        self.last = Some(msg);
        Some(msg)
    }

    /// The state the `second-source` publisher sends beside `clean`: another car,
    /// [`SECOND_SOURCE_OFFSET_M`] to the side (its publisher numbers it).
    pub fn second_source_state(clean: &StateMsg) -> StateMsg {
        StateMsg { x_m: clean.x_m + SECOND_SOURCE_OFFSET_M, ..*clean }
    }
}

/// The line the bridge prints on stderr when a fault starts or ends:
/// `kfc-bridge-sim: FAULT start jump@3..4 monotonic_ns=N t_s=3.000 last_seq=S last_stamp_ns=N`
/// (`end` likewise; `last_*` are the last state published before it, 0 when none).
pub fn transition_line(t: &Transition, now_ns: u64) -> String {
    let (seq, stamp) = t.last.map_or((0, 0), |m| (m.seq, m.stamp_ns));
    format!(
        "kfc-bridge-sim: FAULT {} {} monotonic_ns={now_ns} t_s={:.3} last_seq={seq} last_stamp_ns={stamp}",
        if t.start { "start" } else { "end" },
        t.spec,
        t.t_s
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(s: &str) -> FaultSpec {
        s.parse().unwrap()
    }

    fn err(s: &str) -> String {
        s.parse::<FaultSpec>().unwrap_err().to_string()
    }

    #[test]
    fn specs_parse_with_and_without_values_and_windows() {
        assert_eq!(spec("frozen"), FaultSpec { kind: FaultKind::Frozen, window: Window::ALWAYS });
        assert_eq!(spec("jump@3..4").window, Window { start_s: 3.0, end_s: 4.0 });
        assert_eq!(spec("silence@2.5..").window, Window { start_s: 2.5, end_s: f64::INFINITY });
        assert_eq!(spec("rate=20@1..2").kind, FaultKind::Rate(20.0));
        assert_eq!(spec("nan").kind, FaultKind::Nan(Field::X));
        assert_eq!(spec("inf=theta").kind, FaultKind::Inf(Field::Theta));
        for k in KINDS {
            let name = k.split('[').next().unwrap().replace("=HZ", "=50");
            let s = spec(&format!("{name}@1..2"));
            assert_eq!(s.to_string().parse::<FaultSpec>().unwrap(), s, "{k} round-trips through Display");
        }
        assert_eq!(spec("nan=v@3..4").to_string(), "nan=v@3..4");
        assert_eq!(spec("rate=20").to_string(), "rate=20");
    }

    #[test]
    fn bad_specs_are_errors_that_say_what_is_wrong() {
        assert!(err("").contains("empty fault spec"));
        assert!(err("@3..4").contains("empty fault spec"));
        let e = err("frozn@3..4");
        assert!(e.contains("unknown fault kind `frozn`") && e.contains("frozen-pose"), "{e}");
        assert!(err("rate").contains("needs a value: rate=HZ"));
        assert!(err("rate=fast").contains("`fast` is not a number"));
        assert!(err("rate=0").contains("must be in (0, 1000] Hz"));
        assert!(err("rate=5000").contains("must be in (0, 1000] Hz"));
        assert!(err("rate=nan").contains("must be in (0, 1000] Hz"));
        assert!(err("jump=3").contains("takes no value"));
        assert!(err("nan=z").contains("unknown state field `z`"));
        assert!(err("jump@3").contains("expected @T0..T1 or @T0.."));
        assert!(err("jump@a..4").contains("expected @T0..T1"));
        assert!(err("jump@-1..4").contains("finite and >= 0"));
        assert!(err("jump@1..inf").contains("finite and >= 0"));
        assert!(err("jump@4..3").contains("end must be after the start"));
        assert!(err("jump@3..3").contains("end must be after the start"));
    }

    fn clean(k: u64) -> StateMsg {
        StateMsg {
            stamp_ns: 1_000_000_000 + k * 10_000_000,
            x_m: k as f64 * 0.02,
            y_m: 1.0,
            theta_rad: 0.1,
            v_mps: 2.0,
            ..StateMsg::default()
        }
    }

    /// Run `specs` over 100 states at 100 Hz (bridge steps of 1 ms, the clock started at step
    /// 0); the published states by step.
    fn run(specs: &[&str]) -> (Vec<(u64, StateMsg)>, Vec<Transition>) {
        let specs: Vec<FaultSpec> = specs.iter().map(|s| spec(s)).collect();
        let mut inj = Injector::new(&specs);
        let (mut out, mut transitions) = (Vec::new(), Vec::new());
        for step in 0..1000u64 {
            let now = 1_000_000_000 + step * 1_000_000;
            inj.start_clock(1_000_000_000);
            if step % 10 == 0 {
                inj.update(now, step, &mut transitions);
            }
            if inj.publish_now(step, 10)
                && let Some(m) = inj.apply(&clean(step / 10))
            {
                out.push((step, m));
            }
        }
        (out, transitions)
    }

    fn in_window(out: &[(u64, StateMsg)]) -> Vec<StateMsg> {
        out.iter().filter(|(s, _)| (300..600).contains(s)).map(|(_, m)| *m).collect()
    }

    #[test]
    fn without_faults_every_state_passes_numbered_from_one() {
        let (out, t) = run(&[]);
        assert!(t.is_empty());
        assert_eq!(out.len(), 100);
        for (k, (_, m)) in out.iter().enumerate() {
            assert_eq!(*m, StateMsg { version: WIRE_VERSION, seq: k as u64 + 1, ..clean(k as u64) });
        }
    }

    #[test]
    fn windows_open_and_close_at_their_times_and_report_the_last_state() {
        let (_, t) = run(&["jump@0.3..0.6"]);
        assert_eq!(t.len(), 2);
        assert!(t[0].start && !t[1].start);
        assert!((t[0].t_s - 0.3).abs() < 1e-9 && (t[1].t_s - 0.6).abs() < 1e-9);
        assert_eq!(t[0].last.unwrap().seq, 30, "the state before the window");
        let line = transition_line(&t[0], 42);
        assert_eq!(
            line,
            format!(
                "kfc-bridge-sim: FAULT start jump@0.3..0.6 monotonic_ns=42 t_s=0.300 last_seq=30 last_stamp_ns={}",
                clean(29).stamp_ns
            )
        );
    }

    #[test]
    fn no_fault_is_active_before_the_first_command() {
        let mut inj = Injector::new(&[spec("silence")]);
        let mut t = Vec::new();
        inj.update(5, 0, &mut t);
        assert!(t.is_empty());
        assert!(inj.apply(&clean(0)).is_some());
        inj.start_clock(10);
        inj.update(10, 1, &mut t);
        assert_eq!(t.len(), 1);
        assert!(inj.apply(&clean(1)).is_none());
    }

    #[test]
    fn state_faults_change_only_their_field_within_the_window() {
        let check = |s: &str, f: &dyn Fn(&StateMsg, &StateMsg) -> bool| {
            let (out, _) = run(&[s]);
            assert_eq!(out.len(), 100, "{s}");
            for (step, m) in &out {
                let c = StateMsg { version: WIRE_VERSION, seq: m.seq, ..clean(step / 10) };
                if (300..600).contains(step) {
                    assert!(f(m, &c), "{s} at step {step}: {m:?}");
                } else {
                    assert_eq!(*m, c, "{s} outside its window");
                }
            }
        };
        check("jump@0.3..0.6", &|m, c| m.x_m == c.x_m + JUMP_M && m.y_m == c.y_m + JUMP_M);
        check("offset@0.3..0.6", &|m, c| m.x_m == c.x_m + OFFSET_M && m.y_m == c.y_m);
        check("speed@0.3..0.6", &|m, _| m.v_mps == 1000.0);
        check("speed-step@0.3..0.6", &|m, c| m.v_mps == c.v_mps + 5.0);
        check("nan@0.3..0.6", &|m, c| m.x_m.is_nan() && m.y_m == c.y_m);
        check("inf=v@0.3..0.6", &|m, c| m.v_mps == f64::INFINITY && m.x_m == c.x_m);
        check("heading-flip@0.3..0.6", &|m, c| (m.theta_rad - c.theta_rad - core::f64::consts::PI).abs() < 1e-12);
        check("future@0.3..0.6", &|m, c| m.stamp_ns == c.stamp_ns + FUTURE_NS);
        check("old@0.3..0.6", &|m, c| m.stamp_ns == c.stamp_ns - OLD_NS);
        check("stamp-max@0.3..0.6", &|m, _| m.stamp_ns == u64::MAX);
        check("stamp-zero@0.3..0.6", &|m, _| m.stamp_ns == 0);
        check("bad-version@0.3..0.6", &|m, c| m.version == 2 && m.x_m == c.x_m);
    }

    #[test]
    fn frozen_repeats_the_last_state_with_fresh_stamps_and_frozen_pose_advances_seq() {
        let (out, _) = run(&["frozen@0.3..0.6"]);
        let w = in_window(&out);
        assert_eq!(w.len(), 30);
        assert!(w.iter().all(|m| m.seq == 30 && m.x_m == clean(29).x_m), "{w:?}");
        assert!(w.windows(2).all(|p| p[1].stamp_ns > p[0].stamp_ns), "fresh stamps");
        let after = out.iter().find(|(s, _)| *s == 600).unwrap().1;
        assert_eq!(after.seq, 31, "the count goes on after the window");

        let (out, _) = run(&["frozen-pose@0.3..0.6"]);
        let w = in_window(&out);
        assert!(w.iter().enumerate().all(|(k, m)| m.seq == 31 + k as u64 && m.x_m == clean(29).x_m));
        assert!(w.iter().all(|m| m.v_mps == 2.0 && m.stamp_ns > clean(29).stamp_ns));
    }

    #[test]
    fn future_once_sends_one_state_then_nothing_and_silence_nothing() {
        let (out, _) = run(&["future-once@0.3..0.6"]);
        let w = in_window(&out);
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].stamp_ns, clean(30).stamp_ns + FUTURE_NS);
        assert_eq!(out.len(), 71);
        let (out, _) = run(&["silence@0.3..0.6"]);
        assert!(in_window(&out).is_empty());
        assert_eq!(out.len(), 70);
    }

    #[test]
    fn rate_publishes_at_its_own_rate_from_its_start() {
        let (out, _) = run(&["rate=20@0.3..0.6"]);
        let steps: Vec<u64> = out.iter().map(|(s, _)| *s).filter(|s| (300..600).contains(s)).collect();
        assert_eq!(steps, vec![300, 350, 400, 450, 500, 550]);
        assert!(out.windows(2).all(|p| p[1].1.seq == p[0].1.seq + 1), "no gaps in seq");
    }

    #[test]
    fn seq_reset_counts_from_one_within_the_window_and_restart_from_one_for_good() {
        let (out, _) = run(&["seq-reset@0.3..0.6"]);
        let seqs: Vec<u64> = out.iter().map(|(_, m)| m.seq).collect();
        assert_eq!(&seqs[29..32], &[30, 1, 2]);
        assert_eq!(&seqs[59..61], &[30, 61]);
        let (out, _) = run(&["restart@0.3..0.6"]);
        let seqs: Vec<u64> = out.iter().map(|(_, m)| m.seq).collect();
        assert_eq!(&seqs[29..31], &[30, 1]);
        assert_eq!(seqs[99], 70, "the new source goes on counting");
    }

    #[test]
    fn second_source_is_another_car_beside_this_one() {
        let c = clean(5);
        let o = Injector::second_source_state(&c);
        assert_eq!((o.x_m - c.x_m, o.y_m, o.stamp_ns), (SECOND_SOURCE_OFFSET_M, c.y_m, c.stamp_ns));
        let mut inj = Injector::new(&[spec("second-source@0.3..0.6")]);
        let mut t = Vec::new();
        inj.start_clock(0);
        inj.update(400_000_000, 400, &mut t);
        assert!(inj.active("second-source"));
        assert_eq!(inj.apply(&c).unwrap().x_m, c.x_m, "the bridge's own states are unchanged");
    }
}
