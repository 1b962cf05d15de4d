//! Extracting an FMU (a ZIP archive) with the `zip` crate.

use std::io;
use std::path::Path;

/// Extracts `fmu` into `dir` (created). Entries whose path would leave `dir` (absolute paths,
/// `..`) are refused by the zip crate, which names them.
pub fn extract(fmu: &Path, dir: &Path) -> io::Result<()> {
    let named = |e: &dyn std::fmt::Display| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {e}", fmu.display()),
        )
    };
    let file = std::fs::File::open(fmu)
        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", fmu.display())))?;
    let mut archive = zip::ZipArchive::new(file).map_err(|e| named(&e))?;
    std::fs::create_dir_all(dir)?;
    archive.extract(dir).map_err(|e| named(&e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use zip::write::SimpleFileOptions;

    fn zip_with(names: &[&str]) -> Vec<u8> {
        let mut z = zip::ZipWriter::new(io::Cursor::new(Vec::new()));
        for n in names {
            z.start_file(*n, SimpleFileOptions::default()).unwrap();
            z.write_all(n.as_bytes()).unwrap();
        }
        z.finish().unwrap().into_inner()
    }

    fn tmp(tag: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("fmi-host-{tag}-{}", std::process::id()))
    }

    #[test]
    fn extracts_nested_entries() {
        let d = tmp("ok");
        let fmu = d.with_extension("fmu");
        std::fs::write(
            &fmu,
            zip_with(&["modelDescription.xml", "resources/a/b.txt"]),
        )
        .unwrap();
        extract(&fmu, &d).unwrap();
        assert_eq!(
            std::fs::read_to_string(d.join("resources/a/b.txt")).unwrap(),
            "resources/a/b.txt"
        );
        std::fs::remove_dir_all(&d).unwrap();
        std::fs::remove_file(&fmu).unwrap();
    }

    #[test]
    fn refuses_an_entry_that_leaves_the_folder_and_a_file_that_is_no_zip() {
        let d = tmp("bad");
        let fmu = d.with_extension("fmu");
        std::fs::write(&fmu, zip_with(&["../escaped.txt"])).unwrap();
        assert!(extract(&fmu, &d).is_err());
        assert!(!d.parent().unwrap().join("escaped.txt").exists());
        std::fs::write(&fmu, b"not a zip").unwrap();
        let e = extract(&fmu, &d).unwrap_err().to_string();
        assert!(e.contains(&fmu.display().to_string()), "{e}");
        let _ = std::fs::remove_dir_all(&d);
        std::fs::remove_file(&fmu).unwrap();
    }
}
