//! Reproducible `.fmu` packaging.
//!
//! An FMU is a ZIP archive, written here with the `zip` crate so that the bytes depend only on
//! the inputs: fixed entry order, a fixed timestamp (1980-01-01 00:00, the earliest DOS date),
//! fixed permissions and DEFLATE at a fixed level.
//!
//! Layout:
//! ```text
//! modelDescription.xml
//! binaries/<platform>/<modelIdentifier>.<so|dll|dylib>   one per platform (2.0 or 3.0 folders)
//! documentation/index.html
//! resources/<name>...
//! ```

use std::io::{self, Cursor, Write};
use std::path::Path;

use crate::{FmiVersion, Platform};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, System, ZipWriter};

/// One platform's shared library.
#[derive(Debug, Clone, Copy)]
pub struct Binary<'a> {
    /// The platform; its folder under `binaries/` comes from the platform table.
    pub platform: Platform,
    /// The library's bytes.
    pub bytes: &'a [u8],
}

/// Everything that goes into an FMU.
#[derive(Debug, Clone, Copy)]
pub struct FmuContents<'a> {
    /// The standard of the description, which names the binaries' folders
    /// ([`Platform::folder_for`]).
    pub fmi_version: FmiVersion,
    pub model_identifier: &'a str,
    pub model_description_xml: &'a str,
    /// The shared libraries, at least one; written in platform order.
    pub binaries: &'a [Binary<'a>],
    /// `(relative path under resources/, bytes)`; sorted by the packager.
    pub resources: &'a [(&'a str, &'a [u8])],
    pub documentation_html: Option<&'a str>,
    /// `(relative path under documentation/, bytes)`, e.g. `licenses/LICENSE-MIT` (the folder
    /// FMI 3.0 names for licences); sorted by the packager.
    pub documentation_files: &'a [(&'a str, &'a [u8])],
}

/// Reads a shared library, naming the file if it cannot.
pub fn read_binary(path: &Path) -> io::Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| {
        io::Error::new(
            e.kind(),
            format!("reading shared library {}: {e}", path.display()),
        )
    })
}

/// Builds the FMU and writes it to `out_path` (parent directories are created; written to a
/// temporary file first and renamed, so a failure leaves no partial file).
pub fn package_fmu(out_path: &Path, contents: &FmuContents<'_>) -> io::Result<()> {
    write_atomically(out_path, &fmu_bytes(contents)?)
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
        Err(invalid(format!(
            "invalid resource path '{name}' (relative, with '/')"
        )))
    }
}

fn sorted_unique<'a, T: Copy>(items: &[(&'a str, T)], what: &str) -> io::Result<Vec<(&'a str, T)>> {
    let mut v = items.to_vec();
    v.sort_by(|a, b| a.0.cmp(b.0));
    for w in v.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(invalid(format!("duplicate {what} '{}'", w[0].0)));
        }
    }
    Ok(v)
}

/// The options of every entry: only the contents vary from one build to the next.
fn options(mode: u32) -> SimpleFileOptions {
    SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .compression_level(Some(6))
        .last_modified_time(DateTime::default())
        .unix_permissions(mode)
        // Stated, not left to the zip crate's default, which is the platform it runs on (MS-DOS
        // on Windows, with other attribute bits): the same bytes from every platform.
        .system(System::Unix)
}

fn put(
    zip: &mut ZipWriter<Cursor<Vec<u8>>>,
    name: &str,
    data: &[u8],
    options: SimpleFileOptions,
) -> io::Result<()> {
    zip.start_file(name, options)?;
    zip.write_all(data)
}

/// Writes `files` (sorted, relative paths) under `prefix` (a directory already written), each
/// intermediate directory once.
fn put_tree(
    zip: &mut ZipWriter<Cursor<Vec<u8>>>,
    prefix: &str,
    files: &[(&str, &[u8])],
    file: SimpleFileOptions,
    dir: SimpleFileOptions,
) -> io::Result<()> {
    let mut dirs_done: Vec<String> = Vec::new();
    for (name, bytes) in files {
        let parts: Vec<&str> = name.split('/').collect();
        for k in 1..parts.len() {
            let d = format!("{prefix}{}/", parts[..k].join("/"));
            if !dirs_done.contains(&d) {
                zip.add_directory(d.as_str(), dir)?;
                dirs_done.push(d);
            }
        }
        put(zip, &format!("{prefix}{name}"), bytes, file)?;
    }
    Ok(())
}

/// The FMU archive as bytes (deterministic).
pub fn fmu_bytes(c: &FmuContents<'_>) -> io::Result<Vec<u8>> {
    let id = c.model_identifier;
    if id.is_empty() || !id.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_') {
        return Err(invalid(format!("invalid model identifier '{id}'")));
    }
    let resources = sorted_unique(c.resources, "resource")?;
    let docs = sorted_unique(c.documentation_files, "documentation file")?;
    for (name, _) in resources.iter().chain(&docs) {
        check_relative(name)?;
    }
    if docs.iter().any(|(n, _)| *n == "index.html") {
        return Err(invalid("documentation/index.html is documentation_html's"));
    }
    let platforms: Vec<(&str, Binary)> = c
        .binaries
        .iter()
        .map(|b| (b.platform.folder_for(c.fmi_version), *b))
        .collect();
    // In folder order, as every earlier FMU listed them.
    let platforms = sorted_unique(&platforms, "platform")?;
    if platforms.is_empty() {
        return Err(invalid("an FMU needs at least one binary"));
    }

    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    let (file, exe, dir) = (options(0o644), options(0o755), options(0o755));
    put(
        &mut zip,
        "modelDescription.xml",
        c.model_description_xml.as_bytes(),
        file,
    )?;
    zip.add_directory("binaries/", dir)?;
    for (p, b) in &platforms {
        zip.add_directory(format!("binaries/{p}/"), dir)?;
        put(
            &mut zip,
            &b.platform.library_path_for(c.fmi_version, id),
            b.bytes,
            exe,
        )?;
    }
    if c.documentation_html.is_some() || !docs.is_empty() {
        zip.add_directory("documentation/", dir)?;
    }
    if let Some(doc) = c.documentation_html {
        put(&mut zip, "documentation/index.html", doc.as_bytes(), file)?;
    }
    put_tree(&mut zip, "documentation/", &docs, file, dir)?;
    if !resources.is_empty() {
        zip.add_directory("resources/", dir)?;
    }
    put_tree(&mut zip, "resources/", &resources, file, dir)?;
    Ok(zip.finish()?.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    const ELF: &[u8] = &[0x7f, b'E', b'L', b'F', 0, 0, 0, 0];

    fn contents<'a>(res: &'a [(&'a str, &'a [u8])], bins: &'a [Binary<'a>]) -> FmuContents<'a> {
        FmuContents {
            fmi_version: FmiVersion::Fmi2,
            model_identifier: "m",
            model_description_xml: "<fmiModelDescription/>",
            binaries: bins,
            resources: res,
            documentation_html: Some("<html></html>"),
            documentation_files: &[("licenses/LICENSE-MIT", b"MIT")],
        }
    }

    const LINUX: [Binary<'static>; 1] = [Binary {
        platform: Platform::Linux64,
        bytes: ELF,
    }];

    /// Reads the archive back with the zip crate: (name, compression, size, contents).
    fn list(zip: &[u8]) -> Vec<(String, CompressionMethod, u64, Vec<u8>)> {
        let mut a = zip::ZipArchive::new(Cursor::new(zip)).unwrap();
        (0..a.len())
            .map(|i| {
                let mut f = a.by_index(i).unwrap();
                let mut data = Vec::new();
                f.read_to_end(&mut data).unwrap();
                (f.name().to_string(), f.compression(), f.size(), data)
            })
            .collect()
    }

    #[test]
    fn reproducible_and_ordered() {
        let big = vec![b'a'; 1000];
        let res: [(&str, &[u8]); 2] = [("z/config.toml", b"x = 1\n"), ("a.txt", &big)];
        let win = [
            Binary {
                platform: Platform::Win64,
                bytes: b"MZ",
            },
            LINUX[0],
        ];
        let a = fmu_bytes(&contents(&res, &win)).unwrap();
        let b = fmu_bytes(&contents(&res, &win)).unwrap();
        assert_eq!(a, b);
        let entries = list(&a);
        let names: Vec<&str> = entries.iter().map(|e| e.0.as_str()).collect();
        assert_eq!(
            names,
            [
                "modelDescription.xml",
                "binaries/",
                "binaries/linux64/",
                "binaries/linux64/m.so",
                "binaries/win64/",
                "binaries/win64/m.dll",
                "documentation/",
                "documentation/index.html",
                "documentation/licenses/",
                "documentation/licenses/LICENSE-MIT",
                "resources/",
                "resources/a.txt",
                "resources/z/",
                "resources/z/config.toml",
            ]
        );
        let a_txt = entries.iter().find(|e| e.0 == "resources/a.txt").unwrap();
        assert_eq!((a_txt.1, a_txt.2), (CompressionMethod::Deflated, 1000));
        assert_eq!(a_txt.3, big, "read back as written");
        let so = entries
            .iter()
            .find(|e| e.0 == "binaries/linux64/m.so")
            .unwrap();
        assert_eq!(so.3, ELF);
        // Every entry carries the fixed 1980-01-01 timestamp, and is made by "Unix" (the host
        // byte of each central header's "version made by") with its permissions, whatever
        // platform wrote it.
        let hosts: Vec<u8> = a
            .windows(6)
            .filter(|w| w[..4] == *b"PK\x01\x02")
            .map(|w| w[5])
            .collect();
        assert_eq!(hosts, vec![System::Unix as u8; entries.len()]);
        let mut z = zip::ZipArchive::new(Cursor::new(&a[..])).unwrap();
        for i in 0..z.len() {
            let f = z.by_index(i).unwrap();
            assert_eq!(f.last_modified(), Some(DateTime::default()), "{}", f.name());
            let want = if f.is_dir() || f.name().ends_with(".so") || f.name().ends_with(".dll") {
                0o755
            } else {
                0o644
            };
            assert_eq!(f.unix_mode().map(|m| m & 0o777), Some(want), "{}", f.name());
        }
    }

    #[test]
    fn written_atomically_and_identical_on_disk() {
        let dir = std::env::temp_dir().join(format!("mf-pkg-{}", std::process::id()));
        let out = dir.join("sub/m.fmu");
        let res: [(&str, &[u8]); 1] = [("config.toml", b"x = 1\n")];
        package_fmu(&out, &contents(&res, &LINUX)).unwrap();
        let first = std::fs::read(&out).unwrap();
        package_fmu(&out, &contents(&res, &LINUX)).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), first);
        let leftovers: Vec<_> = std::fs::read_dir(out.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers, [std::ffi::OsString::from("m.fmu")]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn refuses_bad_paths() {
        for bad in ["../x", "/abs", "a\\b", "a//b", "", "./a"] {
            let res: [(&str, &[u8]); 1] = [(bad, b"")];
            assert!(fmu_bytes(&contents(&res, &LINUX)).is_err(), "{bad}");
        }
        let res: [(&str, &[u8]); 2] = [("a", b""), ("a", b"")];
        assert!(fmu_bytes(&contents(&res, &LINUX)).is_err());
        let mut c = contents(&[], &LINUX);
        c.model_identifier = "a-b";
        assert!(fmu_bytes(&c).is_err());
        let e = fmu_bytes(&contents(&[], &[])).unwrap_err();
        assert!(e.to_string().contains("at least one binary"), "{e}");
        let twice = [LINUX[0], LINUX[0]];
        let e = fmu_bytes(&contents(&[], &twice)).unwrap_err();
        assert!(
            e.to_string().contains("duplicate platform 'linux64'"),
            "{e}"
        );
        // documentation files: relative paths, and index.html is documentation_html's
        for (name, why) in [
            ("../LICENSE", "invalid resource path"),
            ("index.html", "documentation_html"),
        ] {
            let mut c = contents(&[], &LINUX);
            let docs: [(&str, &[u8]); 1] = [(name, b"")];
            c.documentation_files = &docs;
            let e = fmu_bytes(&c).unwrap_err();
            assert!(e.to_string().contains(why), "{name}: {e}");
        }
    }
}
