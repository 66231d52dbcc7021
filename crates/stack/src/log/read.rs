//! Reading a log back: the records of an MCAP file (complete or cut short by a kill), joined
//! into ticks for [`summarize`].

use std::collections::BTreeMap;
use std::path::Path;

use kfc_trajectory::Track;

use super::LogError;
use super::schema::json;
use super::summary::{Joined, LogSummary, fault_of, tally};

/// Read the log at `path` and compute the paper's metrics from it, like the in-process runner
/// does from a simulated run: `rmse_t` from the logged state and reference sample of each tick,
/// `rmse_p` and ε by projection on the track's spline, the lap time where the distance
/// travelled along the path reaches the laps asked for (interpolated between ticks).
///
/// A truncated file (the loop was killed) is read up to its last flush.
///
/// # Errors
/// [`LogError`] when the file cannot be read, is not MCAP, or has no `/track`.
///
/// # Panics
/// Never, whatever the file holds (see [`summarize_bytes`]).
pub fn summarize(path: &Path) -> Result<LogSummary, LogError> {
    let buf = std::fs::read(path).map_err(|source| LogError::Io { path: path.to_path_buf(), source })?;
    summarize_bytes(path, &buf)
}

/// [`summarize`] of the bytes of a log; `path` names it in the summary and in errors.
///
/// The `mcap` crate trusts some length fields: on crafted bytes its arithmetic overflows, which
/// panics in a build with overflow checks (debug builds, the tests). Such a panic is caught here
/// (without its message on stderr) and reported as [`LogError::Malformed`].
///
/// # Errors
/// As [`summarize`].
///
/// # Panics
/// Never.
pub fn summarize_bytes(path: &Path, buf: &[u8]) -> Result<LogSummary, LogError> {
    caught::catch(|| read_summary(path, buf))
        .unwrap_or_else(|what| Err(LogError::Malformed { path: path.to_path_buf(), reason: what }))
}

/// Catching a panic of the `mcap` reader on a malformed file as the file's error. The library
/// sets no panic hook (that is the program's to choose): the process's hook reports the panic
/// as it reports any, and the caller gets [`LogError::Malformed`].
mod caught {
    use std::panic::{AssertUnwindSafe, catch_unwind};

    /// `f()`, or the panic's message when it panicked.
    pub fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
        // The reader only reads `buf` and builds its own values: nothing it leaves half-done
        // is seen after a panic.
        catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
            payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into())
        })
    }
}

/// Why [`walk_records`] stopped early: the caller's error, or an MCAP error of a record the
/// caller refused.
enum Stop {
    Log(LogError),
    Mcap(mcap::McapError),
}

impl From<LogError> for Stop {
    fn from(e: LogError) -> Self {
        Self::Log(e)
    }
}

/// Most bytes of one record, chunk contents included: the file's length or 64 MiB, whichever
/// is more. The reader trusts the length fields it reads, and without a cap a corrupted one asks
/// for exabytes (an allocation abort, not an error); no kfc record comes near 64 MiB (the largest,
/// `/track` of a 2000-point track, is about 150 KB) and no uncompressed record is longer than
/// its file.
const MIN_RECORD_LIMIT_BYTES: usize = 64 << 20;

/// Call `f` on each record of the MCAP bytes `buf` in file order, chunks opened (a missing end
/// magic allowed), every record length capped (see [`MIN_RECORD_LIMIT_BYTES`]). Returns the
/// number of records read and the MCAP error that ended the file early, if one did; an error of
/// `f` stops the walk and is returned.
fn walk_records(
    buf: &[u8],
    mut f: impl FnMut(mcap::records::Record<'_>) -> Result<(), Stop>,
) -> Result<(usize, Option<mcap::McapError>), Stop> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_record_length_limit(buf.len().max(MIN_RECORD_LIMIT_BYTES));
    let mut reader = LinearReader::new_with_options(options);
    let (mut pos, mut records) = (0, 0);
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(buf.len() - pos);
                reader.insert(n).copy_from_slice(&buf[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => match mcap::parse_record(opcode, data) {
                Ok(record) => {
                    records += 1;
                    f(record)?;
                }
                Err(e) => return Ok((records, Some(e))),
            },
            Err(e) => return Ok((records, Some(e))),
        }
    }
    Ok((records, None))
}

/// One message of a kfc-car log, joined into its tick (or taken as the track); a message that
/// does not decode is an error naming the file, the topic and the field.
fn take_message(
    path: &Path,
    topic: &str,
    data: &[u8],
    track: &mut Option<json::Track>,
    ticks: &mut BTreeMap<u64, Joined>,
) -> Result<(), LogError> {
    let json_err = |topic: &str, source| LogError::Json { path: path.to_path_buf(), topic: topic.to_string(), source };
    match topic {
        "/track" => {
            if track.is_some() {
                return Err(LogError::BadTrack {
                    path: path.to_path_buf(),
                    reason: "more than one /track message".into(),
                });
            }
            *track = Some(serde_json::from_slice(data).map_err(|e| json_err(topic, e))?);
        }
        "/car/state" => {
            let s: json::State = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            let j = ticks.entry(s.tick).or_default();
            j.state = Some(s.state);
            j.accepted = s.accepted;
        }
        "/reference/sample" => {
            let s: json::ReferenceSample = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            ticks.entry(s.tick).or_default().reference = Some([s.x_m, s.y_m]);
        }
        "/controller/status" => {
            let s: json::ControllerStatus = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            let j = ticks.entry(s.tick).or_default();
            // Older logs have no `fault`: the brake's text names it.
            j.fault = s.fault.or_else(|| s.brake.as_deref().and_then(fault_of));
            j.brake = s.brake.is_some();
            j.status = s.status;
            j.stopping = s.stopping;
        }
        "/loop/timing" => {
            let s: json::TickTiming = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            let j = ticks.entry(s.tick).or_default();
            j.deadline_ns = Some(s.timing.deadline_ns);
            j.step_ns = Some(s.timing.step_ns);
            j.deadline_misses = s.timing.deadline_misses;
            j.wake_late_ns = s.timing.wake_late_ns;
        }
        _ => {}
    }
    Ok(())
}

/// The body of [`summarize_bytes`], which may panic inside `mcap` on malformed data.
fn read_summary(path: &Path, buf: &[u8]) -> Result<LogSummary, LogError> {
    let mut out = LogSummary { file: path.display().to_string(), times_increasing: true, ..LogSummary::default() };
    let mut track: Option<json::Track> = None;
    let mut ticks: BTreeMap<u64, Joined> = BTreeMap::new();
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let (records, stopped) = walk_records(buf, |record| {
        use mcap::records::Record;
        let (header, data) = match record {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic);
                return Ok(());
            }
            Record::Metadata(md) if md.name == "kfc.run" => {
                out.run = md.metadata;
                return Ok(());
            }
            Record::Metadata(md) if md.name == "kfc.log" => {
                out.ticks_dropped = md.metadata.get("ticks_dropped").and_then(|v| v.parse().ok());
                out.file_ticks_written = md.metadata.get("ticks_written").and_then(|v| v.parse().ok());
                return Ok(());
            }
            Record::Message { header, data } => (header, data),
            _ => return Ok(()),
        };
        let Some(topic) = topics.get(&header.channel_id).map(String::as_str) else {
            return Err(Stop::Mcap(mcap::McapError::UnknownChannel(header.sequence, header.channel_id)));
        };
        *out.messages.entry(topic.to_string()).or_insert(0) += 1;
        if topic != "/track" && topic != "/reference/path" {
            if let Some(&prev) = last_time.get(topic) {
                out.times_increasing &= header.log_time > prev;
            }
            last_time.insert(topic.to_string(), header.log_time);
        }
        take_message(path, topic, &data, &mut track, &mut ticks).map_err(Stop::Log)
    })
    .map_err(|stop| match stop {
        Stop::Log(e) => e,
        Stop::Mcap(e) => LogError::Corrupt { path: path.to_path_buf(), reason: e.to_string() },
    })?;
    // An MCAP error ends the reading: without the magic the file is not MCAP, before the track it
    // is corrupted, after it the rest is lost (a killed loop's last chunk).
    let truncated = match stopped {
        None => false,
        Some(source @ mcap::McapError::BadMagic) if records == 0 => {
            return Err(LogError::Mcap { path: path.to_path_buf(), source });
        }
        Some(e) if track.is_none() => {
            return Err(LogError::Corrupt { path: path.to_path_buf(), reason: e.to_string() });
        }
        Some(_) => true,
    };
    out.truncated = truncated || out.ticks_dropped.is_none();
    out.controller = out.run.get("controller").cloned();
    let track = track.ok_or_else(|| LogError::NoTrack(path.to_path_buf()))?;
    let centre = check_track(&track).map_err(|reason| LogError::BadTrack { path: path.to_path_buf(), reason })?;
    out.track = track.name.clone();
    let laps = track.laps;
    let reference = match (&track.reference_x_m, &track.reference_y_m) {
        (Some(x), Some(y)) => {
            Some((x.iter().zip(y).map(|(&x, &y)| [x, y]).collect::<Vec<_>>(), track.reference_closed.unwrap_or(true)))
        }
        _ => None,
    };
    tally(&mut out, &centre, reference.as_ref().map(|(p, c)| (&p[..], *c)), laps, &ticks);
    Ok(out)
}

/// The `/track` message's track: equal lengths, the centre line checked as every track is
/// ([`Track::new`]), and a reference path a path can be made of.
fn check_track(t: &json::Track) -> Result<Track, String> {
    let n = t.x_m.len();
    if t.y_m.len() != n || t.w_right_m.len() != n || t.w_left_m.len() != n {
        return Err(format!(
            "x_m, y_m, w_right_m and w_left_m have different lengths ({n}, {}, {}, {})",
            t.y_m.len(),
            t.w_right_m.len(),
            t.w_left_m.len()
        ));
    }
    let points = |x: &[f64], y: &[f64], closed: bool, what: &str| -> Result<(), String> {
        if x.len() != y.len() {
            return Err(format!("{what}: x and y have different lengths ({}, {})", x.len(), y.len()));
        }
        if x.len() < 4 {
            return Err(format!("{what}: {} point(s), a track needs at least 4", x.len()));
        }
        if let Some(i) = (0..x.len()).find(|&i| !(x[i].is_finite() && y[i].is_finite())) {
            return Err(format!("{what}: point {i} is not finite"));
        }
        if let Some(i) = (1..x.len()).find(|&i| x[i] == x[i - 1] && y[i] == y[i - 1]) {
            return Err(format!("{what}: point {i} repeats the point before it"));
        }
        // The geometry a track file must have (no fold-back, coordinates in range).
        let polygon: Vec<[f64; 2]> = x.iter().zip(y).map(|(&x, &y)| [x, y]).collect();
        kfc_trajectory::geometry::check_polyline(&polygon, closed)
            .map_err(|(i, kind)| format!("{what}: point {i}: {kind}"))
    };
    let centre = t.x_m.iter().zip(&t.y_m).map(|(&x, &y)| [x, y]).collect();
    let track = Track::new(t.name.clone(), centre, t.w_right_m.clone(), t.w_left_m.clone())
        .map_err(|e| format!("centre line: {e}"))?;
    if let (Some(x), Some(y)) = (&t.reference_x_m, &t.reference_y_m) {
        points(x, y, t.reference_closed.unwrap_or(true), "reference path")?;
    }
    Ok(track)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_in_the_reader_is_caught_with_its_message() {
        assert_eq!(caught::catch(|| 7), Ok(7));
        let e = caught::catch(|| -> u8 { panic!("overflow in a length") }).unwrap_err();
        assert_eq!(e, "overflow in a length");
        let n = 3;
        let e = caught::catch(|| -> u8 { panic!("{n} bytes") }).unwrap_err();
        assert_eq!(e, "3 bytes");
    }

    #[test]
    fn malformed_track_messages_are_named_errors() {
        let track = |n: usize| json::Track {
            name: "t".into(),
            laps: 1,
            x_m: (0..n).map(|i| 5.0 * (std::f64::consts::TAU * i as f64 / n as f64).cos()).collect(),
            y_m: (0..n).map(|i| 5.0 * (std::f64::consts::TAU * i as f64 / n as f64).sin()).collect(),
            w_right_m: vec![1.0; n],
            w_left_m: vec![1.0; n],
            reference_x_m: None,
            reference_y_m: None,
            reference_closed: None,
        };
        assert!(check_track(&track(5)).is_ok());
        for n in [0, 1] {
            let e = check_track(&track(n)).unwrap_err();
            assert!(e.starts_with("centre line: "), "{n} points: {e}");
        }
        let mut t = track(5);
        t.y_m.pop();
        assert!(check_track(&t).unwrap_err().contains("different lengths"));
        let mut t = track(5);
        t.w_left_m[2] = -1.0;
        let e = check_track(&t).unwrap_err();
        assert!(e.starts_with("centre line: ") && e.contains("negative width"), "{e}");
        let mut t = track(5);
        t.x_m = vec![1.0; 5];
        t.y_m = vec![1.0; 5];
        assert!(check_track(&t).unwrap_err().starts_with("centre line: "));
        let mut t = track(5);
        t.reference_x_m = Some(vec![0.0, 1.0]);
        t.reference_y_m = Some(vec![0.0, 1.0]);
        assert!(check_track(&t).unwrap_err().contains("reference path: 2 point(s)"));
        // Out and back along a line: the centre line folds back at its ends.
        let mut t = track(6);
        t.x_m = vec![0.0, 10.0, 20.0, 30.0, 20.0, 10.0];
        t.y_m = vec![0.0, 0.0, 0.0, 0.0, 1e-4, 1e-4];
        let e = check_track(&t).unwrap_err();
        assert!(e.starts_with("centre line: ") && e.contains("turns by 180.0°"), "{e}");
        let mut t = track(5);
        t.reference_x_m = Some(vec![0.0, 1.0, 2.0, 1.0]);
        t.reference_y_m = Some(vec![0.0, 0.0, 0.0, 0.001]);
        t.reference_closed = Some(false);
        assert!(check_track(&t).unwrap_err().contains("reference path: point 2: the track turns"));
    }
}
