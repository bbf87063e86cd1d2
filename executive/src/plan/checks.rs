//! The checks every section's validator uses: a value must be positive, finite, an odd integer,
//! a whole number of another; each failure names the key (dotted, as in the file) and the value.

use super::ConfigError;
use plant::Vec3;

pub fn invalid(key: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> ConfigError {
    ConfigError { key: key.to_owned(), value: value.to_string(), reason: reason.into() }
}

pub fn positive(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(invalid(key, v, "must be a positive number")) }
}

pub fn non_negative(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(invalid(key, v, "must be zero or a positive number")) }
}

pub fn finite(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() { Ok(v) } else { Err(invalid(key, v, "must be a finite number")) }
}

pub fn vec3(key: &str, v: [f64; 3], check: fn(&str, f64) -> Result<f64, ConfigError>) -> Result<Vec3, ConfigError> {
    for (i, x) in v.iter().enumerate() {
        check(&format!("{key}[{i}]"), *x)?;
    }
    Ok(Vec3::from(v))
}

pub fn positive_odd(key: &str, v: i64) -> Result<u32, ConfigError> {
    match u32::try_from(v) {
        Ok(n) if n % 2 == 1 => Ok(n),
        _ => Err(invalid(key, v, "must be a positive odd integer")),
    }
}

/// A positive whole number of milliseconds.
pub fn positive_ms(key: &str, v: u32) -> Result<u32, ConfigError> {
    if v == 0 { Err(invalid(key, v, "must be a positive number of milliseconds")) } else { Ok(v) }
}

/// The number of whole `unit`s in `value`, if it is one (to a part in 10⁹).
pub fn whole_multiple(value: f64, unit: f64) -> Option<u64> {
    let n = (value / unit).round();
    (n >= 1.0 && ((value / unit) - n).abs() < 1e-9 * n.max(1.0)).then_some(n as u64)
}
