//! Reproducible `.fmu` packaging.
//!
//! An FMU is a ZIP archive. This module writes one with a small ZIP writer
//! of its own (PKWARE APPNOTE 6.3: local headers, central directory, end
//! record; no ZIP64, no encryption) so that the bytes depend only on the
//! inputs: fixed entry order, a fixed timestamp (1980-01-01 00:00, the
//! earliest DOS date), fixed permissions, raw DEFLATE from `miniz_oxide` at
//! a fixed level (or stored when that is not smaller).
//!
//! Layout:
//! ```text
//! modelDescription.xml
//! binaries/linux64/<modelIdentifier>.so
//! documentation/index.html
//! resources/<name>...
//! ```

use std::io;
use std::path::Path;

/// Everything that goes into an FMU.
#[derive(Debug, Clone, Copy)]
pub struct FmuContents<'a> {
    pub model_identifier: &'a str,
    pub model_description_xml: &'a str,
    /// The shared library for linux64 (its bytes).
    pub linux64_binary: &'a [u8],
    /// `(relative path under resources/, bytes)`; sorted by the packager.
    pub resources: &'a [(&'a str, &'a [u8])],
    pub documentation_html: Option<&'a str>,
}

/// Builds the FMU and writes it to `out_path` (parent directories are
/// created; written to a temporary file first and renamed).
pub fn package_fmu(
    out_path: &Path,
    model_identifier: &str,
    model_description_xml: &str,
    so_path: &Path,
    resources: &[(&str, &[u8])],
    documentation_html: &str,
) -> io::Result<()> {
    let binary = std::fs::read(so_path).map_err(|e| {
        io::Error::new(
            e.kind(),
            format!("reading shared library {}: {e}", so_path.display()),
        )
    })?;
    let bytes = fmu_bytes(&FmuContents {
        model_identifier,
        model_description_xml,
        linux64_binary: &binary,
        resources,
        documentation_html: Some(documentation_html),
    })?;
    write_atomically(out_path, &bytes)
}

/// Writes `bytes` to `path` via a temporary sibling file and a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

/// Finds the shared library `lib<lib_name>.so` that Cargo built alongside
/// the running executable: in its directory or the parent (Cargo puts
/// examples in `target/<profile>/examples/` and libraries in
/// `target/<profile>/`). For packaging helpers run with `cargo run`.
pub fn cdylib_beside_current_exe(lib_name: &str) -> io::Result<std::path::PathBuf> {
    let exe = std::env::current_exe()?;
    let file = format!("lib{lib_name}.so");
    let mut dir = exe.parent();
    for _ in 0..2 {
        let Some(d) = dir else { break };
        let candidate = d.join(&file);
        if candidate.is_file() {
            return Ok(candidate);
        }
        dir = d.parent();
    }
    Err(io::Error::new(
        io::ErrorKind::NotFound,
        format!("{file} not found beside {}", exe.display()),
    ))
}

fn invalid(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg.into())
}

fn check_relative(name: &str) -> io::Result<()> {
    let ok = !name.is_empty()
        && !name.starts_with('/')
        && !name.contains('\\')
        && !name.contains('\0')
        && name
            .split('/')
            .all(|c| !c.is_empty() && c != "." && c != "..");
    if ok {
        Ok(())
    } else {
        Err(invalid(format!("invalid resource path '{name}'")))
    }
}

/// The FMU archive as bytes (deterministic).
pub fn fmu_bytes(c: &FmuContents<'_>) -> io::Result<Vec<u8>> {
    let id = c.model_identifier;
    if id.is_empty() || !id.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_') {
        return Err(invalid(format!("invalid model identifier '{id}'")));
    }
    let mut resources: Vec<(&str, &[u8])> = c.resources.to_vec();
    resources.sort_by(|a, b| a.0.cmp(b.0));
    for w in resources.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(invalid(format!("duplicate resource '{}'", w[0].0)));
        }
    }
    for (name, _) in &resources {
        check_relative(name)?;
    }

    let mut zip = ZipWriter::default();
    zip.file(
        "modelDescription.xml",
        c.model_description_xml.as_bytes(),
        false,
    )?;
    zip.dir("binaries/")?;
    zip.dir("binaries/linux64/")?;
    zip.file(&format!("binaries/linux64/{id}.so"), c.linux64_binary, true)?;
    if let Some(doc) = c.documentation_html {
        zip.dir("documentation/")?;
        zip.file("documentation/index.html", doc.as_bytes(), false)?;
    }
    if !resources.is_empty() {
        zip.dir("resources/")?;
        let mut dirs_done: Vec<String> = Vec::new();
        for (name, bytes) in &resources {
            // intermediate directories, each once
            let parts: Vec<&str> = name.split('/').collect();
            for k in 1..parts.len() {
                let d = format!("resources/{}/", parts[..k].join("/"));
                if !dirs_done.contains(&d) {
                    zip.dir(&d)?;
                    dirs_done.push(d);
                }
            }
            zip.file(&format!("resources/{name}"), bytes, false)?;
        }
    }
    zip.finish()
}

/// DOS date of 1980-01-01: ((1980-1980) << 9) | (1 << 5) | 1.
const DOS_DATE: u16 = 0x0021;
const DOS_TIME: u16 = 0;
const DEFLATE_LEVEL: u8 = 6;

struct Entry {
    name: String,
    method: u16,
    crc: u32,
    compressed: u32,
    size: u32,
    offset: u32,
    external_attr: u32,
}

#[derive(Default)]
struct ZipWriter {
    out: Vec<u8>,
    entries: Vec<Entry>,
}

fn u16le(v: &mut Vec<u8>, x: u16) {
    v.extend_from_slice(&x.to_le_bytes());
}
fn u32le(v: &mut Vec<u8>, x: u32) {
    v.extend_from_slice(&x.to_le_bytes());
}

fn too_big() -> io::Error {
    invalid("archive too large (ZIP64 is not supported)")
}

impl ZipWriter {
    fn flags(name: &str) -> u16 {
        // bit 11: file name is UTF-8
        if name.is_ascii() {
            0
        } else {
            0x0800
        }
    }

    fn add(&mut self, name: &str, data: &[u8], external_attr: u32) -> io::Result<()> {
        let crc = crc32fast::hash(data);
        let deflated = if data.is_empty() {
            Vec::new()
        } else {
            miniz_oxide::deflate::compress_to_vec(data, DEFLATE_LEVEL)
        };
        let (method, payload): (u16, &[u8]) = if !data.is_empty() && deflated.len() < data.len() {
            (8, &deflated)
        } else {
            (0, data)
        };
        let size = u32::try_from(data.len()).map_err(|_| too_big())?;
        let compressed = u32::try_from(payload.len()).map_err(|_| too_big())?;
        let offset = u32::try_from(self.out.len()).map_err(|_| too_big())?;
        let name_len = u16::try_from(name.len()).map_err(|_| invalid("name too long"))?;
        let o = &mut self.out;
        u32le(o, 0x0403_4b50);
        u16le(o, 20); // version needed: 2.0 (deflate, directories)
        u16le(o, Self::flags(name));
        u16le(o, method);
        u16le(o, DOS_TIME);
        u16le(o, DOS_DATE);
        u32le(o, crc);
        u32le(o, compressed);
        u32le(o, size);
        u16le(o, name_len);
        u16le(o, 0); // extra field length
        o.extend_from_slice(name.as_bytes());
        o.extend_from_slice(payload);
        self.entries.push(Entry {
            name: name.to_string(),
            method,
            crc,
            compressed,
            size,
            offset,
            external_attr,
        });
        if self.entries.len() > u16::MAX as usize {
            return Err(too_big());
        }
        Ok(())
    }

    fn file(&mut self, name: &str, data: &[u8], executable: bool) -> io::Result<()> {
        let mode: u32 = if executable { 0o100755 } else { 0o100644 };
        self.add(name, data, mode << 16)
    }

    fn dir(&mut self, name: &str) -> io::Result<()> {
        debug_assert!(name.ends_with('/'));
        // Unix mode in the high half, MS-DOS directory attribute in the low.
        self.add(name, &[], (0o040755 << 16) | 0x10)
    }

    fn finish(mut self) -> io::Result<Vec<u8>> {
        let cd_start = u32::try_from(self.out.len()).map_err(|_| too_big())?;
        for e in &self.entries {
            let o = &mut self.out;
            u32le(o, 0x0201_4b50);
            u16le(o, (3 << 8) | 20); // made by: Unix, version 2.0
            u16le(o, 20);
            u16le(o, Self::flags(&e.name));
            u16le(o, e.method);
            u16le(o, DOS_TIME);
            u16le(o, DOS_DATE);
            u32le(o, e.crc);
            u32le(o, e.compressed);
            u32le(o, e.size);
            u16le(o, e.name.len() as u16);
            u16le(o, 0); // extra
            u16le(o, 0); // comment
            u16le(o, 0); // disk number start
            u16le(o, 0); // internal attributes
            u32le(o, e.external_attr);
            u32le(o, e.offset);
            o.extend_from_slice(e.name.as_bytes());
        }
        let cd_end = u32::try_from(self.out.len()).map_err(|_| too_big())?;
        let n = self.entries.len() as u16;
        let o = &mut self.out;
        u32le(o, 0x0605_4b50);
        u16le(o, 0);
        u16le(o, 0);
        u16le(o, n);
        u16le(o, n);
        u32le(o, cd_end - cd_start);
        u32le(o, cd_start);
        u16le(o, 0); // comment length
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contents<'a>(res: &'a [(&'a str, &'a [u8])]) -> FmuContents<'a> {
        FmuContents {
            model_identifier: "m",
            model_description_xml: "<fmiModelDescription/>",
            linux64_binary: &[0x7f, b'E', b'L', b'F', 0, 0, 0, 0],
            resources: res,
            documentation_html: Some("<html></html>"),
        }
    }

    /// Reads back the central directory: (name, method, size, offset).
    fn list(zip: &[u8]) -> Vec<(String, u16, u32)> {
        let eocd = zip.len() - 22;
        assert_eq!(&zip[eocd..eocd + 4], &0x0605_4b50u32.to_le_bytes());
        let n = u16::from_le_bytes([zip[eocd + 10], zip[eocd + 11]]) as usize;
        let mut p = u32::from_le_bytes(zip[eocd + 16..eocd + 20].try_into().unwrap()) as usize;
        let mut out = Vec::new();
        for _ in 0..n {
            assert_eq!(&zip[p..p + 4], &0x0201_4b50u32.to_le_bytes());
            let method = u16::from_le_bytes([zip[p + 10], zip[p + 11]]);
            let size = u32::from_le_bytes(zip[p + 24..p + 28].try_into().unwrap());
            let nl = u16::from_le_bytes([zip[p + 28], zip[p + 29]]) as usize;
            let name = String::from_utf8(zip[p + 46..p + 46 + nl].to_vec()).unwrap();
            out.push((name, method, size));
            p += 46 + nl;
        }
        out
    }

    #[test]
    fn reproducible_and_ordered() {
        let big = vec![b'a'; 1000];
        let res: [(&str, &[u8]); 2] = [("z/config.toml", b"x = 1\n"), ("a.txt", &big)];
        let a = fmu_bytes(&contents(&res)).unwrap();
        let b = fmu_bytes(&contents(&res)).unwrap();
        assert_eq!(a, b);
        let names: Vec<String> = list(&a).into_iter().map(|e| e.0).collect();
        assert_eq!(
            names,
            [
                "modelDescription.xml",
                "binaries/",
                "binaries/linux64/",
                "binaries/linux64/m.so",
                "documentation/",
                "documentation/index.html",
                "resources/",
                "resources/a.txt",
                "resources/z/",
                "resources/z/config.toml",
            ]
        );
        let a_txt = list(&a)
            .into_iter()
            .find(|e| e.0 == "resources/a.txt")
            .unwrap();
        assert_eq!((a_txt.1, a_txt.2), (8, 1000), "deflated when smaller");
    }

    #[test]
    fn refuses_bad_paths() {
        for bad in ["../x", "/abs", "a\\b", "a//b", "", "./a"] {
            let res: [(&str, &[u8]); 1] = [(bad, b"")];
            assert!(fmu_bytes(&contents(&res)).is_err(), "{bad}");
        }
        let res: [(&str, &[u8]); 2] = [("a", b""), ("a", b"")];
        assert!(fmu_bytes(&contents(&res)).is_err());
        let mut c = contents(&[]);
        c.model_identifier = "a-b";
        assert!(fmu_bytes(&c).is_err());
    }
}
