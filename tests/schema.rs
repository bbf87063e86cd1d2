//! The JSON reports against `docs/report-schema.md`, both ways: the real binary's output for
//! `sim`, `run` (lockstep and real time), `baseline`, `doctor`, `compare` and `replay` (and
//! `replay --worst`) is flattened into
//! field paths, and every path that comes out must be documented there with a type its value
//! has, and every documented path must come out (unless the page marks it optional, or it sits
//! below an absent key, a null, or an empty array or map). A field added to a report's types, or
//! dropped from them, fails here until the page says so.
//!
//! The page's tables follow `<!-- schema: NAME -->` markers (`<!-- schema: run with sim -->`:
//! `run` holds `sim`'s fields too); the first column is the path in backticks, the second its
//! type (see the page's opening for the form).

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use system_tests::{FAILSAFE_OFF, config_file, exclusive, executive, failure, json, temp_dir};

const SCHEMA_PAGE: &str = include_str!("../docs/report-schema.md");

/// One documented field.
#[derive(Debug, Clone, PartialEq)]
struct Field {
    base: String,
    nullable: bool,
    optional: bool,
}

/// One table of the page: its rows as written, and the table whose fields it holds too.
#[derive(Debug, Default)]
struct Table {
    rows: Vec<(String, Field)>,
    with: Option<String>,
}

const PRIMITIVES: [&str; 8] = ["string", "integer", "number", "boolean", "object", "array", "map", "json"];

/// The page's tables, by name.
fn tables(page: &str) -> Result<BTreeMap<String, Table>, String> {
    let mut tables: BTreeMap<String, Table> = BTreeMap::new();
    let mut current: Option<String> = None;
    for (n, line) in page.lines().enumerate() {
        let line = line.trim();
        if let Some(marker) = line.strip_prefix("<!-- schema:").and_then(|m| m.strip_suffix("-->")) {
            let mut words = marker.split_whitespace();
            let name = words.next().ok_or(format!("line {}: a schema marker without a name", n + 1))?.to_owned();
            let with = match (words.next(), words.next()) {
                (None, _) => None,
                (Some("with"), Some(other)) => Some(other.to_owned()),
                _ => return Err(format!("line {}: `{line}`: expected `<!-- schema: NAME [with OTHER] -->`", n + 1)),
            };
            tables.insert(name.clone(), Table { rows: Vec::new(), with });
            current = Some(name);
        } else if line.starts_with('#') {
            current = None;
        } else if let (Some(name), Some(row)) = (&current, line.strip_prefix("| `")) {
            let cells: Vec<&str> = row.split('|').collect();
            let (Some(path), Some(kind)) = (cells[0].trim().strip_suffix('`'), cells.get(1)) else {
                return Err(format!("line {}: `{line}`: expected | `path` | type | meaning |", n + 1));
            };
            let kind = kind.trim();
            let (kind, optional) = kind.strip_suffix(", optional").map_or((kind, false), |k| (k, true));
            let (base, nullable) = kind.strip_suffix(" or null").map_or((kind, false), |k| (k, true));
            tables.get_mut(name).expect("the current table").rows.push((path.to_owned(), Field { base: base.to_owned(), nullable, optional }));
        }
    }
    for (name, table) in &tables {
        for (path, field) in &table.rows {
            if !PRIMITIVES.contains(&field.base.as_str()) && !tables.contains_key(&field.base) {
                return Err(format!("schema {name}: `{path}` has type `{}`, neither a JSON type nor a table of the page", field.base));
            }
        }
        if let Some(other) = table.with.as_ref().filter(|o| !tables.contains_key(*o)) {
            return Err(format!("schema {name} holds the fields of `{other}`, which the page does not define"));
        }
    }
    Ok(tables)
}

fn join(prefix: &str, path: &str) -> String {
    if prefix.is_empty() { path.to_owned() } else { format!("{prefix}.{path}") }
}

/// Every field of table `name`, with the fields of the tables it names as types below their
/// paths, under `prefix`.
fn expand(tables: &BTreeMap<String, Table>, name: &str, prefix: &str, out: &mut BTreeMap<String, Field>) {
    let table = &tables[name];
    if let Some(other) = &table.with {
        expand(tables, other, prefix, out);
    }
    for (path, field) in &table.rows {
        let path = join(prefix, path);
        out.insert(path.clone(), field.clone());
        if tables.contains_key(&field.base) {
            expand(tables, &field.base, &path, out);
        }
    }
}

/// The documented fields of report `name`.
fn schema(name: &str) -> BTreeMap<String, Field> {
    let tables = tables(SCHEMA_PAGE).unwrap_or_else(|e| panic!("docs/report-schema.md: {e}"));
    assert!(tables.contains_key(name), "docs/report-schema.md has no `<!-- schema: {name} -->` table");
    let mut fields = BTreeMap::new();
    expand(&tables, name, "", &mut fields);
    fields
}

/// The path one level up: `a.b` → `a`, `a[]` → `a`, `a[].b` → `a[]`, `a` → ``.
fn parent(path: &str) -> &str {
    if let Some(p) = path.strip_suffix("[]") {
        return p;
    }
    path.rfind('.').map_or("", |i| &path[..i])
}

/// What came out at one documented path: the values, whether any held something (a value that
/// is not null, an empty array or an empty object), and the paths as written in the report.
#[derive(Debug, Default)]
struct Found {
    values: Vec<Value>,
    filled: bool,
    written: BTreeSet<String>,
}

/// Every path of `value` as the schema names it: a key that is a name becomes the schema's
/// `<name>` where no field of that key is documented.
fn flatten(value: &Value, path: &str, written: &str, schema: &BTreeMap<String, Field>, out: &mut BTreeMap<String, Found>) {
    if !path.is_empty() {
        let filled = match value {
            Value::Null => false,
            Value::Array(a) => !a.is_empty(),
            Value::Object(o) => !o.is_empty(),
            _ => true,
        };
        let entry = out.entry(path.to_owned()).or_default();
        entry.values.push(value.clone());
        entry.filled |= filled;
        entry.written.insert(written.to_owned());
    }
    if schema.get(path).is_some_and(|f| f.base == "json") {
        return;
    }
    match value {
        Value::Object(o) => {
            for (key, v) in o {
                let literal = join(path, key);
                let child = if schema.contains_key(&literal) {
                    literal
                } else {
                    schema.keys().find(|p| parent(p) == path && p[path.len()..].trim_start_matches('.').starts_with('<')).cloned().unwrap_or(literal)
                };
                flatten(v, &child, &join(written, key), schema, out);
            }
        }
        Value::Array(a) => {
            for v in a {
                flatten(v, &format!("{path}[]"), &format!("{written}[]"), schema, out);
            }
        }
        _ => {}
    }
}

/// Whether `value` has the documented type.
fn has_type(value: &Value, field: &Field) -> bool {
    match (value, field.base.as_str()) {
        (Value::Null, _) => field.nullable || field.base == "json",
        (_, "json") => true,
        (Value::String(_), "string") => true,
        (Value::Number(n), "integer") => n.is_u64() || n.is_i64(),
        (Value::Number(_), "number") => true,
        (Value::Bool(_), "boolean") => true,
        (Value::Array(_), "array") => true,
        (Value::Object(_), "object" | "map") => true,
        (Value::Object(_), other) => !PRIMITIVES.contains(&other),
        _ => false,
    }
}

/// What is wrong with `report` against schema `name`: undocumented fields, fields of another
/// type than documented, documented fields that did not come out.
fn check(name: &str, report: &Value) -> Vec<String> {
    let schema = schema(name);
    let mut found = BTreeMap::new();
    flatten(report, "", "", &schema, &mut found);
    let mut problems = Vec::new();
    for (path, f) in &found {
        let written: Vec<&str> = f.written.iter().map(String::as_str).filter(|w| w != path).collect();
        let as_written = if written.is_empty() { String::new() } else { format!(" (written `{}`)", written.join("`, `")) };
        match schema.get(path) {
            None => problems.push(format!("{name}: `{path}` comes out but docs/report-schema.md does not document it (e.g. {})", f.values[0])),
            Some(field) => {
                if let Some(v) = f.values.iter().find(|v| !has_type(v, field)) {
                    problems.push(format!("{name}: `{path}`{as_written} is documented as {}{} but came out as {v}", field.base, if field.nullable { " or null" } else { "" }));
                }
            }
        }
    }
    for (path, field) in &schema {
        let above = parent(path);
        let expected = !field.optional && (above.is_empty() || found.get(above).is_some_and(|f| f.filled));
        if expected && !found.contains_key(path) {
            problems.push(format!("{name}: docs/report-schema.md documents `{path}` ({}), which did not come out", field.base));
        }
    }
    problems
}

fn assert_matches(name: &str, what: &str, report: &Value) {
    let problems = check(name, report);
    assert!(problems.is_empty(), "{what} against docs/report-schema.md:\n  {}", problems.join("\n  "));
}

/// `executive ARGS`, which must succeed, as the one JSON object it prints.
fn report_of(args: &[&str]) -> Value {
    let out = executive(args);
    assert!(out.status.success(), "executive {}: {}", args.join(" "), failure(&out));
    json(&out)
}

#[test]
fn every_report_is_documented_field_by_field_in_report_schema_md() {
    let _machine = exclusive();
    let dir = temp_dir("schema");
    let (setpoint, helix, realtime) = (dir.join("setpoint"), dir.join("helix"), dir.join("realtime"));
    let setpoint_out = setpoint.to_str().expect("a UTF-8 path");
    let helix_out = helix.to_str().expect("a UTF-8 path");
    let realtime_out = realtime.to_str().expect("a UTF-8 path");

    assert_matches("sim", "sim --json", &report_of(&["sim", "--json", "--out", setpoint_out]));
    assert_matches("sim", "sim --scenario helix --controller smc --disturbance --json", &report_of(&["sim", "--scenario", "helix", "--controller", "smc", "--disturbance", "--json", "--out", helix_out]));
    assert_matches("run", "run --mode lockstep --duration 1 --json", &report_of(&["run", "--mode", "lockstep", "--duration", "1", "--json"]));
    let off = config_file("schema-rt", FAILSAFE_OFF);
    // The plant frozen for 10 ms: late timing for the worst placement below, on any machine.
    assert_matches("run", "run --duration 0.5 --json (real time)", &report_of(&["run", "--duration", "0.5", "--config", &off, "--json", "--out", realtime_out, "--fault", "freeze-plant@0.2:0.01"]));
    assert_matches("baseline", "baseline --duration 0.2 --json", &report_of(&["baseline", "--duration", "0.2", "--json"]));
    let doctor = executive(&["doctor", "--json"]);
    assert!(matches!(doctor.status.code(), Some(0 | 1)), "doctor: {}", failure(&doctor));
    assert_matches("doctor", "doctor --json", &json(&doctor));
    assert_matches("compare", "compare of two sim folders", &report_of(&["compare", setpoint_out, helix_out, "--json"]));
    assert_matches("compare", "compare of a real-time run and a sim", &report_of(&["compare", realtime_out, setpoint_out, "--json"]));
    assert_matches("replay", "replay of the real-time run", &report_of(&["replay", realtime_out, "--json"]));
    let lockstep = dir.join("lockstep");
    report_of(&["run", "--mode", "lockstep", "--duration", "0.5", "--json", "--out", lockstep.to_str().expect("a UTF-8 path")]);
    assert_matches("replay", "replay of a lockstep run", &report_of(&["replay", lockstep.to_str().expect("a UTF-8 path"), "--json"]));
    assert_matches("worst", "replay --worst 4", &report_of(&["replay", realtime_out, "--worst", "4", "--json"]));
    let manifest = |dir: &std::path::Path| serde_json::from_str::<Value>(&std::fs::read_to_string(dir.join("manifest.json")).expect("a manifest")).expect("JSON");
    assert_matches("manifest", "manifest.json of a sim", &manifest(&setpoint));
    let realtime_manifest = manifest(&realtime);
    assert_matches("manifest", "manifest.json of a real-time run", &realtime_manifest);
    assert_eq!(realtime_manifest["status"], "complete", "{realtime_manifest}");
    assert!(realtime_manifest["outputs"].as_array().unwrap().iter().any(|o| o == "timing-script.bin"), "{realtime_manifest}");
}

#[test]
fn the_check_fails_on_an_undocumented_a_missing_or_a_mistyped_field() {
    let good = serde_json::json!({
        "scenario": "setpoint", "controller": "ntsmc", "attitude_controller": "cascade-pid", "boundary": "saturation", "disturbance": false, "seed": 1,
        "duration_s": 30.0, "metrics": {"settling_s": {"x": 6.1, "y": 6.1, "z": 2.6, "total": null}}, "trajectory_digest": "ab", "estimation": null,
    });
    assert_eq!(check("sim", &good), Vec::<String>::new());
    let mut extra = good.clone();
    extra["metrics"]["settling_s"]["w"] = 1.0.into();
    assert!(check("sim", &extra).iter().any(|p| p.contains("`metrics.settling_s.w` comes out")), "{:?}", check("sim", &extra));
    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("seed");
    assert!(check("sim", &missing).iter().any(|p| p.contains("`seed`") && p.contains("did not come out")), "{:?}", check("sim", &missing));
    let mut mistyped = good.clone();
    mistyped["seed"] = 1.5.into();
    assert!(check("sim", &mistyped).iter().any(|p| p.contains("`seed` is documented as integer")), "{:?}", check("sim", &mistyped));
    let mut null = good.clone();
    null["trajectory_digest"] = Value::Null;
    assert!(!check("sim", &null).is_empty(), "a null where none is documented");
    // A key that is a name: the schema's `<task>`.
    let figures = serde_json::json!({"health": {"runs": 3.0}});
    let mut custom = good.clone();
    custom["task_figures"] = figures;
    assert_eq!(check("sim", &custom), Vec::<String>::new());
}
