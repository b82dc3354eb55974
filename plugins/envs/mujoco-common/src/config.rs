//! Reading an env's JSON config: the same object checks and messages in every MuJoCo plugin.

use augur_plugin::serde_json::{Map, Value};
use augur_plugin::{Error, Result};

/// The config's keys and values: `null` reads as `{}`, anything but an object is an error.
pub fn object(config: &Value) -> Result<Option<&Map<String, Value>>> {
    match config {
        Value::Null => Ok(None),
        Value::Object(map) => Ok(Some(map)),
        other => Err(Error::invalid(format!("config must be a JSON object, got {other}"))),
    }
}

/// `max_steps`: a positive integer that fits in u32.
pub fn max_steps(value: &Value) -> Result<u32> {
    value
        .as_u64()
        .filter(|&n| n >= 1 && n <= u32::MAX as u64)
        .map(|n| n as u32)
        .ok_or_else(|| Error::invalid(format!("config 'max_steps' must be a positive integer, got {value}")))
}

/// `assets_dir`: a string (its use is [`crate::assets::find`]'s business).
pub fn assets_dir(value: &Value) -> Result<()> {
    if value.is_string() {
        Ok(())
    } else {
        Err(Error::invalid(format!("config 'assets_dir' must be a string, got {value}")))
    }
}

/// The error for a key the env does not know, listing the ones it does.
pub fn unknown_key(key: &str, known: &[&str]) -> Error {
    Error::invalid(format!("unknown config key '{key}' (known: {})", known.join(", ")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use augur_plugin::serde_json::json;

    #[test]
    fn messages_name_the_key_and_the_value() {
        assert!(object(&json!(null)).unwrap().is_none());
        assert!(object(&json!([1])).unwrap_err().message().contains("must be a JSON object, got [1]"));
        assert_eq!(max_steps(&json!(7)).unwrap(), 7);
        assert!(max_steps(&json!(0)).unwrap_err().message().contains("'max_steps' must be a positive integer, got 0"));
        assert!(assets_dir(&json!(3)).is_err() && assets_dir(&json!("/x")).is_ok());
        assert_eq!(
            unknown_key("mzae", &["maze", "max_steps"]).message(),
            "unknown config key 'mzae' (known: maze, max_steps)"
        );
    }
}
