//! Open-loop plant replay: drive the plant from a log of rotor speed commands and write the
//! state, so the plant can be checked against other simulators and recorded flights.
//!
//! Input `t,om1,om2,om3,om4` (s, rad/s), each row held from its `t` to the next row's. The
//! vehicle starts at rest at the origin, level, rotors at hover speed. Output: one row per input
//! row after the first, the state at that row's `t`, columns `t` then [`PlantState::FIELDS`].

use crate::plan::Plan;
use plant::{PlantState, Quadrotor, Vec3};
use std::io::{BufRead, Write};

/// A command log that cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{origin}: line {line}: {message}")]
    Input { origin: String, line: usize, message: String },
    #[error("{origin}: {source}")]
    Io { origin: String, source: std::io::Error },
}

const HEADER: [&str; 5] = ["t", "om1", "om2", "om3", "om4"];

/// Replays `input` (named `origin` in errors) into `output`; returns the rows written.
pub fn replay(plan: &Plan, input: impl BufRead, origin: &str, mut output: impl Write, out_name: &str) -> Result<u64, ReplayError> {
    let bad = |line: usize, message: String| ReplayError::Input { origin: origin.to_owned(), line, message };
    let io = |source| ReplayError::Io { origin: out_name.to_owned(), source };
    let mut lines = input.lines().enumerate().map(|(i, l)| (i + 1, l));
    let header = match lines.next() {
        Some((_, Ok(h))) => h,
        Some((_, Err(e))) => return Err(ReplayError::Io { origin: origin.to_owned(), source: e }),
        None => return Err(bad(1, "empty file: expected the header `t,om1,om2,om3,om4`".into())),
    };
    let columns: Vec<&str> = header.trim().split(',').map(str::trim).collect();
    if columns != HEADER {
        return Err(bad(1, format!("header is `{}`, expected `t,om1,om2,om3,om4`", header.trim())));
    }
    let mut out_header = vec!["t"];
    out_header.extend(PlantState::FIELDS);
    writeln!(output, "{}", out_header.join(",")).map_err(io)?;

    let v = &plan.flight.vehicle;
    let mut plant = Quadrotor::new(v.airframe, PlantState::hovering_at(Vec3::zeros(), &v.airframe), v.integration_step_s);
    let mut held: Option<(f64, [f64; 4])> = None;
    let mut rows = 0;
    for (n, line) in lines {
        let line = line.map_err(|e| ReplayError::Io { origin: origin.to_owned(), source: e })?;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 5 {
            return Err(bad(n, format!("{} fields, expected 5", fields.len())));
        }
        let mut values = [0.0; 5];
        for (i, (v, name)) in values.iter_mut().zip(HEADER).enumerate() {
            *v = fields[i].parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| bad(n, format!("`{name}` = `{}` is not a finite number", fields[i])))?;
        }
        let t = values[0];
        let command = [values[1], values[2], values[3], values[4]];
        if let Some((t_prev, prev)) = held {
            if t <= t_prev {
                return Err(bad(n, format!("`t` = {t} does not increase (previous row: {t_prev})")));
            }
            if t - t_prev > MAX_GAP_S {
                return Err(bad(n, format!("`t` = {t} is {:.3} s after the previous row: more than {MAX_GAP_S} s of held command", t - t_prev)));
            }
            plant.step(&prev, &Vec3::zeros(), t - t_prev);
            let state = plant.state().to_array();
            let mut row = t.to_string();
            for v in state {
                row.push(',');
                row.push_str(&v.to_string());
            }
            writeln!(output, "{row}").map_err(io)?;
            rows += 1;
        }
        held = Some((t, command));
    }
    if rows == 0 {
        return Err(bad(1, "no rows to replay: give at least two rows (the command holds from one row's `t` to the next)".into()));
    }
    output.flush().map_err(io)?;
    Ok(rows)
}

/// Longest step between two rows: a command held longer is a gap in the recording, not a replay.
const MAX_GAP_S: f64 = 1.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn run(input: &str) -> Result<String, ReplayError> {
        let plan = Plan::new(Config::default()).unwrap();
        let mut out = Vec::new();
        replay(&plan, input.as_bytes(), "in.csv", &mut out, "out.csv")?;
        Ok(String::from_utf8(out).unwrap())
    }

    #[test]
    fn hover_commands_keep_the_vehicle_at_the_origin() {
        let h = plant::Airframe::default().hover_rotor_speed();
        let mut input = String::from("t,om1,om2,om3,om4\n");
        for k in 0..=10 {
            input.push_str(&format!("{},{h},{h},{h},{h}\n", f64::from(k) * 0.1));
        }
        let out = run(&input).unwrap();
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines.len(), 11, "header + one row per input row after the first");
        assert!(lines[0].starts_with("t,x,y,z,vx,vy,vz,qx,qy,qz,qw,p,q,r,Om1"));
        let last: Vec<f64> = lines[10].split(',').map(|v| v.parse().unwrap()).collect();
        assert!((last[0] - 1.0).abs() < 1e-12);
        assert!(last[1..4].iter().all(|v| v.abs() < 1e-9));
        assert_eq!(last[10], 1.0, "qw");
    }

    #[test]
    fn bad_input_names_the_line_and_the_field() {
        let e = run("t,om1,om2,om3\n").unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("header"), "{e}");
        let e = run("t,om1,om2,om3,om4\n0,1,2,3,4\n0.1,1,x,3,4\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("`om2`"), "{e}");
        let e = run("t,om1,om2,om3,om4\n0,1,2,3,4\n0,1,2,3,4\n").unwrap_err().to_string();
        assert!(e.contains("does not increase"), "{e}");
        for no_rows in ["t,om1,om2,om3,om4\n", "t,om1,om2,om3,om4\n0,1,2,3,4\n"] {
            let e = run(no_rows).unwrap_err().to_string();
            assert!(e.contains("no rows to replay"), "{e}");
        }
        let e = run("t,om1,om2,om3,om4\n0,1,2,3,4\n0.5,1,2,3,4\n2.5,1,2,3,4\n").unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("2.000 s after"), "{e}");
    }
}
