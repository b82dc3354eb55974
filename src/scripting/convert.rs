//! Conversions between rhai values and JSON / numbers, option maps with typo detection, and
//! "did you mean" suggestions.

use rhai::{Array, Dynamic, EvalAltResult, Map};
use serde_json::Value;

pub type RR<T> = Result<T, Box<EvalAltResult>>;

pub fn fail<T>(msg: impl Into<String>) -> RR<T> {
    Err(msg.into().into())
}

/// Levenshtein distance (small strings only).
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let cost = (a[i - 1] != b[j - 1]) as usize;
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// `" (did you mean 'k'?)"` when a valid name is close, else empty.
pub fn suggest(name: &str, valid: &[&str]) -> String {
    let best =
        valid.iter().map(|v| (edit_distance(&name.to_lowercase(), &v.to_lowercase()), *v)).min_by_key(|(d, _)| *d);
    match best {
        Some((d, v)) if d <= 2.max(name.len() / 3) => format!(" (did you mean '{v}'?)"),
        _ => String::new(),
    }
}

/// The error for an unknown property of `type_name`.
pub fn unknown_field(type_name: &str, name: &str, valid: &[&str]) -> Box<EvalAltResult> {
    format!("{type_name} has no field '{name}'{}; valid fields: {}", suggest(name, valid), valid.join(", ")).into()
}

/// Checks that every key of an options map is known.
pub fn check_keys(what: &str, map: &Map, valid: &[&str]) -> RR<()> {
    for k in map.keys() {
        if !valid.contains(&k.as_str()) {
            return fail(format!(
                "unknown {what} option '{k}'{}; valid options: {}",
                suggest(k, valid),
                valid.join(", ")
            ));
        }
    }
    Ok(())
}

pub fn num(d: &Dynamic) -> Option<f64> {
    if let Ok(i) = d.as_int() { Some(i as f64) } else { d.as_float().ok() }
}

pub fn want_f64(what: &str, d: &Dynamic) -> RR<f64> {
    num(d).ok_or_else(|| format!("{what} must be a number, got {}", d.type_name()).into())
}

pub fn want_u64(what: &str, d: &Dynamic) -> RR<u64> {
    match d.as_int() {
        Ok(i) if i >= 0 => Ok(i as u64),
        Ok(i) => fail(format!("{what} must be a non-negative integer, got {i}")),
        Err(t) => fail(format!("{what} must be an integer, got {t}")),
    }
}

pub fn want_str(what: &str, d: &Dynamic) -> RR<String> {
    d.clone().into_string().map_err(|t| format!("{what} must be a string, got {t}").into())
}

pub fn floats(what: &str, d: &Dynamic) -> RR<Vec<f32>> {
    let arr = d
        .clone()
        .into_array()
        .map_err(|t| -> Box<EvalAltResult> { format!("{what} must be an array of numbers, got {t}").into() })?;
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            num(x)
                .map(|v| v as f32)
                .ok_or_else(|| format!("{what}[{i}] must be a number, got {}", x.type_name()).into())
        })
        .collect()
}

pub fn float_array(xs: &[f32]) -> Dynamic {
    Dynamic::from_array(xs.iter().map(|&x| Dynamic::from_float(x as f64)).collect())
}

/// A nested array of floats for a tensor of `shape` (the leading dim dropped when `drop_lead`).
pub fn nested(data: &[f32], shape: &[usize]) -> Dynamic {
    if shape.len() <= 1 {
        return float_array(data);
    }
    let inner: usize = shape[1..].iter().product();
    let arr: Array = (0..shape[0]).map(|i| nested(&data[i * inner..(i + 1) * inner], &shape[1..])).collect();
    Dynamic::from_array(arr)
}

pub fn to_json(d: &Dynamic) -> RR<Value> {
    if d.is_unit() {
        return Ok(Value::Null);
    }
    if let Ok(b) = d.as_bool() {
        return Ok(Value::Bool(b));
    }
    if let Ok(i) = d.as_int() {
        return Ok(Value::from(i));
    }
    if let Ok(f) = d.as_float() {
        return Ok(serde_json::Number::from_f64(f).map(Value::Number).unwrap_or(Value::Null));
    }
    if d.is_string() {
        return Ok(Value::String(d.clone().into_string().unwrap()));
    }
    if d.is_array() {
        let a = d.clone().into_array().unwrap();
        return a.iter().map(to_json).collect::<RR<Vec<_>>>().map(Value::Array);
    }
    if d.is_map() {
        let m = d.clone().cast::<Map>();
        let mut out = serde_json::Map::new();
        for (k, v) in m {
            out.insert(k.to_string(), to_json(&v)?);
        }
        return Ok(Value::Object(out));
    }
    if let Some(r) = d.clone().try_cast::<super::api::record::Record>() {
        return to_json(&Dynamic::from_map(r.map.clone()));
    }
    fail(format!("a {} cannot be used as a config value", d.type_name()))
}

pub fn from_json(v: &Value) -> Dynamic {
    match v {
        Value::Null => Dynamic::UNIT,
        Value::Bool(b) => Dynamic::from_bool(*b),
        Value::Number(n) => match n.as_i64() {
            Some(i) => Dynamic::from_int(i),
            None => Dynamic::from_float(n.as_f64().unwrap_or(f64::NAN)),
        },
        Value::String(s) => Dynamic::from(s.clone()),
        Value::Array(a) => Dynamic::from_array(a.iter().map(from_json).collect()),
        Value::Object(o) => {
            let mut m = Map::new();
            for (k, v) in o {
                m.insert(k.as_str().into(), from_json(v));
            }
            Dynamic::from_map(m)
        }
    }
}

/// A float for display: up to 4 decimals, no trailing zeros beyond one.
pub fn fmt_float(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 1e-3) {
        return format!("{x:.3e}");
    }
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0');
    if s.ends_with('.') { format!("{s}0") } else { s.to_string() }
}

/// A value for tables and records: floats shortened, strings bare.
pub fn show(d: &Dynamic) -> String {
    if let Ok(f) = d.as_float() {
        return fmt_float(f);
    }
    if d.is_string() {
        return d.clone().into_string().unwrap();
    }
    if d.is_unit() {
        return "-".into();
    }
    if d.is_array() {
        let a = d.clone().into_array().unwrap();
        return format!("[{}]", a.iter().map(show).collect::<Vec<_>>().join(", "));
    }
    d.to_string()
}

/// A factory id no plugin provides, with the closest loaded id suggested.
impl From<crate::plugin_host::UnknownFactory> for Box<EvalAltResult> {
    fn from(e: crate::plugin_host::UnknownFactory) -> Self {
        let known: Vec<&str> = e.known.iter().map(String::as_str).collect();
        format!("{e}{}", suggest(&e.id, &known)).into()
    }
}
