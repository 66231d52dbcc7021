//! Every field of `car.toml`, set to the values a typo or a bad script gives (0, negative, NaN,
//! ±inf, 1e300, the largest and smallest 64-bit integers, a string): the file loads and plans
//! a lap, or the error names that field and its line. Never a panic, an abort or a hang.

use kfc_stack::car_config::CarConfig;

const EXTREMES: [&str; 10] =
    ["0", "-1", "nan", "inf", "-inf", "1e300", "-1e300", "18446744073709551615", "-9223372036854775808", "\"x\""];

/// The default configuration written out: every section and field, one `key = value` a line.
fn full_file() -> String {
    let mut c = CarConfig::default();
    c.log.path = Some("run.mcap".into());
    c.log.max_bytes = Some(1 << 20);
    c.log.max_s = Some(60.0);
    c.realtime.priority = Some(10);
    c.realtime.cpu = Some(0);
    toml::to_string(&c).unwrap()
}

#[test]
fn every_field_at_an_extreme_loads_or_names_the_field_and_its_line() {
    let text = full_file();
    let lines: Vec<&str> = text.lines().collect();
    let mut section = String::new();
    let mut edited = 0;
    for (i, line) in lines.iter().enumerate() {
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = name.to_string();
            continue;
        }
        let Some((key, _)) = line.split_once(" = ") else { continue };
        let path = if section.is_empty() { key.to_string() } else { format!("{section}.{key}") };
        for value in EXTREMES {
            let mut changed = lines.clone();
            let new = format!("{key} = {value}");
            changed[i] = &new;
            let file = changed.join("\n");
            edited += 1;
            let started = std::time::Instant::now();
            match CarConfig::parse(&file, "car.toml").and_then(|c| c.trajectory().map(|(_, t)| (c, t))) {
                Ok((_, traj)) => {
                    let lap = traj.lap_time_s();
                    assert!(lap.is_finite() && lap > 0.0, "{path} = {value}: accepted with a lap of {lap} s");
                }
                Err(e) => {
                    // The field itself, or a field whose range it moved (a bias needs its time
                    // constant, dynamic_above_mps must stay above kinematic_below_mps): named by
                    // path, placed on a line of the file.
                    assert!(e.line.is_some_and(|l| l >= 1 && l <= lines.len()), "{path} = {value}: {e}");
                    let named =
                        e.field == path || e.field.starts_with(&format!("{section}.")) || e.message.contains(key);
                    assert!(named, "{path} = {value}: the error names {:?}: {e}", e.field);
                }
            }
            assert!(started.elapsed().as_secs() < 10, "{path} = {value}: took {:?}", started.elapsed());
        }
    }
    assert!(edited > 500, "only {edited} edits: the file has fewer fields than expected");
}
