//! Extracting an FMU: the part of the ZIP format (PKWARE APPNOTE) an FMU written by
//! `model_description::package_fmu` or any ordinary zip tool uses: the end-of-central-directory
//! record, central directory entries, local headers, methods 0 (stored) and 8 (deflate).
//! No ZIP64, no encryption, no multi-disk archives.

use std::io;
use std::path::{Component, Path};

fn bad(what: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, what.into())
}

fn u16_at(b: &[u8], at: usize) -> io::Result<usize> {
    b.get(at..at + 2)
        .map(|s| u16::from_le_bytes([s[0], s[1]]) as usize)
        .ok_or_else(|| bad("truncated zip"))
}

fn u32_at(b: &[u8], at: usize) -> io::Result<usize> {
    b.get(at..at + 4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
        .ok_or_else(|| bad("truncated zip"))
}

/// The entries of a ZIP archive as (name, contents).
pub fn entries(zip: &[u8]) -> io::Result<Vec<(String, Vec<u8>)>> {
    const EOCD: u32 = 0x0605_4b50;
    const CENTRAL: usize = 0x0201_4b50;
    const LOCAL: usize = 0x0403_4b50;
    // The end record is the last 22 bytes plus a comment of at most 65535 bytes.
    let min_start = zip.len().saturating_sub(22 + 65_535);
    let eocd = (min_start..=zip.len().saturating_sub(22))
        .rev()
        .find(|&i| zip[i..i + 4] == EOCD.to_le_bytes())
        .ok_or_else(|| bad("no end-of-central-directory record: not a zip file"))?;
    let count = u16_at(zip, eocd + 10)?;
    let mut at = u32_at(zip, eocd + 16)?;
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        if u32_at(zip, at)? != CENTRAL {
            return Err(bad("bad central directory entry"));
        }
        let method = u16_at(zip, at + 10)?;
        let csize = u32_at(zip, at + 20)?;
        let usize_ = u32_at(zip, at + 24)?;
        let name_len = u16_at(zip, at + 28)?;
        let extra_len = u16_at(zip, at + 30)?;
        let comment_len = u16_at(zip, at + 32)?;
        let local = u32_at(zip, at + 42)?;
        let name = zip
            .get(at + 46..at + 46 + name_len)
            .ok_or_else(|| bad("truncated name"))?;
        let name = String::from_utf8_lossy(name).into_owned();
        at += 46 + name_len + extra_len + comment_len;
        if u32_at(zip, local)? != LOCAL {
            return Err(bad(format!("{name}: bad local header")));
        }
        let data_at = local + 30 + u16_at(zip, local + 26)? + u16_at(zip, local + 28)?;
        let raw = zip
            .get(data_at..data_at + csize)
            .ok_or_else(|| bad(format!("{name}: truncated data")))?;
        let data = match method {
            0 => raw.to_vec(),
            8 => miniz_oxide::inflate::decompress_to_vec(raw)
                .map_err(|e| bad(format!("{name}: inflate: {e:?}")))?,
            m => return Err(bad(format!("{name}: compression method {m} not supported"))),
        };
        if data.len() != usize_ {
            return Err(bad(format!("{name}: size mismatch")));
        }
        out.push((name, data));
    }
    Ok(out)
}

/// Extract `fmu` into `dir` (created); refuses entries that would leave `dir`.
pub fn extract(fmu: &Path, dir: &Path) -> io::Result<()> {
    let bytes = std::fs::read(fmu)
        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", fmu.display())))?;
    for (name, data) in entries(&bytes)? {
        let rel = Path::new(&name);
        if rel.components().any(|c| !matches!(c, Component::Normal(_))) {
            return Err(bad(format!("{name}: unsafe path in archive")));
        }
        let path = dir.join(rel);
        if name.ends_with('/') {
            std::fs::create_dir_all(&path)?;
            continue;
        }
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&path, data)?;
    }
    Ok(())
}
