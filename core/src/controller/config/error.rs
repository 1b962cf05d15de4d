//! A refused configuration: which key, its value and what is allowed; and TOML's own errors
//! turned into that form, naming the key as the user wrote it.

use alloc::string::{String, ToString};
#[cfg(feature = "std")]
use alloc::vec::Vec;
use core::fmt;

/// A configuration refused: which key, its value, and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    /// Dotted key path, e.g. `channel[2].estimator.window`.
    pub key: String,
    /// The refused value, as text.
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

impl ConfigError {
    /// Build an error for `key`.
    pub fn new(
        key: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        ConfigError {
            key: key.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "configuration key `{}` = {}: {}",
            self.key, self.value, self.allowed
        )
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ConfigError {}

/// The dotted key (with `[[array]]` indices, 1-based) and raw value text at byte `pos` of a TOML
/// document, so that type errors name the key as the user wrote it.
#[cfg(feature = "std")]
fn key_at(text: &str, pos: usize) -> (String, String) {
    let pos = pos.min(text.len());
    let line_start = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[pos..].find('\n').map_or(text.len(), |i| pos + i);
    let line = text[line_start..line_end].trim();
    let mut table = String::new();
    let mut counts: Vec<(String, usize)> = Vec::new();
    // Headers up to and including the line at `pos` (errors about a whole table point at it).
    for l in text[..line_end].lines() {
        let l = l.trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|r| r.strip_suffix("]]")) {
            let name = name.trim().to_string();
            let n = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, c)) => {
                    *c += 1;
                    *c
                }
                None => {
                    counts.push((name.clone(), 1));
                    1
                }
            };
            table = format!("{name}[{n}]");
        } else if let Some(name) = l.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
            let name = name.trim();
            // A sub-table of the current array element, e.g. [channel.estimator].
            table = match name.split_once('.') {
                Some((head, tail)) => match counts.iter().find(|(k, _)| k == head) {
                    Some((_, c)) => format!("{head}[{c}].{tail}"),
                    None => name.to_string(),
                },
                None => name.to_string(),
            };
        }
    }
    match line.split_once('=') {
        Some((k, v)) => {
            let written = k.trim();
            // An empty quoted key (`"" = 1`) is named as written.
            let k = match written.trim_matches('"') {
                "" => written,
                bare => bare,
            };
            let key = if table.is_empty() {
                k.to_string()
            } else {
                format!("{table}.{k}")
            };
            (key, v.trim().to_string())
        }
        None => (table.clone(), String::from("(table)")),
    }
}

/// One-line error naming the key for a TOML parse or schema error.
#[cfg(feature = "std")]
pub(super) fn toml_error(text: &str, e: &toml::de::Error) -> ConfigError {
    let msg = e
        .message()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    let Some(span) = e.span() else {
        return ConfigError::new(toml_error_key(&msg), "-", msg);
    };
    let pos = span.start.min(text.len());
    let line_no = text[..pos].matches('\n').count() + 1;
    let msg = format!("{msg} (line {line_no})");
    if msg.starts_with("missing field") {
        // The span is the table that lacks the field: name the field inside it.
        let (table, _) = key_at(text, pos);
        let table = if text[pos..].trim_start().starts_with('[') {
            table
        } else {
            String::new()
        };
        let field = toml_error_key(&msg);
        let key = if table.is_empty() {
            field
        } else {
            format!("{table}.{field}")
        };
        return ConfigError::new(key, "(missing)", msg);
    }
    if msg.contains("expected `]`") {
        // An unclosed array is noticed on a later line: name the key whose brackets are open.
        let before = &text[..text[..pos].rfind('\n').unwrap_or(0)];
        let mut offset = before.len();
        for l in before.lines().rev() {
            offset -= l.len().min(offset);
            if l.contains('=') && l.matches('[').count() > l.matches(']').count() {
                let (key, value) = key_at(text, offset);
                let key = if key.is_empty() {
                    written_at(text, offset, text[..offset].matches('\n').count() + 1)
                } else {
                    key
                };
                return ConfigError::new(key, value, msg);
            }
            offset = offset.saturating_sub(1);
        }
    }
    let (key, value) = key_at(text, pos);
    if key.is_empty() {
        return ConfigError::new(written_at(text, pos, line_no), value, msg);
    }
    ConfigError::new(key, value, msg)
}

/// The name of a line whose key is empty (neither `key = value` nor a table header, before any
/// table): what the user wrote there, or its number when it is blank.
#[cfg(feature = "std")]
fn written_at(text: &str, pos: usize, line_no: usize) -> String {
    let line = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let end = text[line..].find('\n').map_or(text.len(), |i| line + i);
    let written: String = text[line..end].trim().chars().take(60).collect();
    if written.is_empty() {
        format!("(line {line_no})")
    } else {
        written
    }
}

/// Best-effort key name from a TOML/serde message such as "missing field `alpha`".
#[cfg(feature = "std")]
fn toml_error_key(msg: &str) -> String {
    if let Some(start) = msg.find('`') {
        if let Some(len) = msg[start + 1..].find('`') {
            return msg[start + 1..start + 1 + len].to_string();
        }
    }
    "(document)".to_string()
}
