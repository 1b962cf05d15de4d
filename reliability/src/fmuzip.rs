//! Just enough of the zip format to unpack a `.fmu`: the central directory, stored and deflated
//! entries. No zip64, no encryption (the project's packager writes neither).

use std::path::{Component, Path};

fn u16_at(b: &[u8], at: usize) -> Result<u16, String> {
    b.get(at..at + 2)
        .map(|s| u16::from_le_bytes([s[0], s[1]]))
        .ok_or_else(|| format!("zip: truncated at {at}"))
}

fn u32_at(b: &[u8], at: usize) -> Result<u32, String> {
    b.get(at..at + 4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
        .ok_or_else(|| format!("zip: truncated at {at}"))
}

/// The entries of a zip archive: (name, contents); directories have names ending in '/'.
pub fn entries(zip: &[u8]) -> Result<Vec<(String, Vec<u8>)>, String> {
    let eocd = (0..=zip.len().saturating_sub(22))
        .rev()
        .find(|&i| zip[i..].starts_with(&[0x50, 0x4b, 0x05, 0x06]))
        .ok_or("zip: no end of central directory")?;
    let n = u16_at(zip, eocd + 10)? as usize;
    let mut at = u32_at(zip, eocd + 16)? as usize;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        if u32_at(zip, at)? != 0x0201_4b50 {
            return Err("zip: bad central directory entry".into());
        }
        let method = u16_at(zip, at + 10)?;
        let csize = u32_at(zip, at + 20)? as usize;
        let usize_ = u32_at(zip, at + 24)? as usize;
        let name_len = u16_at(zip, at + 28)? as usize;
        let extra_len = u16_at(zip, at + 30)? as usize;
        let comment_len = u16_at(zip, at + 32)? as usize;
        let local = u32_at(zip, at + 42)? as usize;
        let name = String::from_utf8_lossy(
            zip.get(at + 46..at + 46 + name_len)
                .ok_or("zip: truncated name")?,
        )
        .into_owned();
        at += 46 + name_len + extra_len + comment_len;
        if u32_at(zip, local)? != 0x0403_4b50 {
            return Err(format!("zip: bad local header for {name}"));
        }
        let data_at =
            local + 30 + u16_at(zip, local + 26)? as usize + u16_at(zip, local + 28)? as usize;
        let raw = zip
            .get(data_at..data_at + csize)
            .ok_or_else(|| format!("zip: truncated data of {name}"))?;
        let data = match method {
            0 => raw.to_vec(),
            8 => miniz_oxide::inflate::decompress_to_vec(raw)
                .map_err(|e| format!("zip: inflating {name}: {e:?}"))?,
            m => return Err(format!("zip: {name}: unsupported method {m}")),
        };
        if data.len() != usize_ {
            return Err(format!("zip: {name}: size mismatch"));
        }
        out.push((name, data));
    }
    Ok(out)
}

/// Unpack `fmu` into `dir` (created). Refuses entries that would escape `dir`.
pub fn extract(fmu: &Path, dir: &Path) -> Result<(), String> {
    let bytes = std::fs::read(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    for (name, data) in entries(&bytes)? {
        let rel = Path::new(&name);
        if rel.components().any(|c| !matches!(c, Component::Normal(_))) {
            return Err(format!("zip: unsafe entry name {name}"));
        }
        let path = dir.join(rel);
        if name.ends_with('/') {
            std::fs::create_dir_all(&path).map_err(|e| e.to_string())?;
        } else {
            if let Some(p) = path.parent() {
                std::fs::create_dir_all(p).map_err(|e| e.to_string())?;
            }
            std::fs::write(&path, data).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}
