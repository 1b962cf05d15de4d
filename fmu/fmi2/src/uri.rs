//! `fmuResourceLocation` (a `file:` URI) to a directory path.
//!
//! The URI is parsed by the `url` crate. Turning it into a path differs by
//! platform: on Windows it must give `C:\dir` for `file:///C:/dir` and
//! `\\host\share\dir` for `file://host/share/dir` (every Windows host passes
//! one of these forms). `Url::to_file_path` exists only for the platform it
//! is compiled for, so the Windows rule is the pure function
//! [`windows_path`], used by the Windows build and tested everywhere.

use std::path::PathBuf;

use url::Url;

/// Turns `fmuResourceLocation` into a directory path. Accepts
/// `file:///abs/path`, `file://localhost/abs/path` and `file:/abs/path`,
/// percent-decoded; on Windows also `file:///C:/dir` and
/// `file://host/share/dir` (UNC). Anything else is an error message.
pub fn resource_uri_to_path(uri: &str) -> Result<PathBuf, String> {
    let url = parse(uri)?;
    #[cfg(windows)]
    {
        windows_path(&url).map(PathBuf::from)
    }
    #[cfg(not(windows))]
    {
        if url.host_str().is_some_and(|h| !h.is_empty()) {
            return Err(format!("'{uri}' names a remote host"));
        }
        url.to_file_path()
            .map_err(|()| format!("'{uri}' is not an absolute file path"))
    }
}

/// Parses `uri` as an absolute `file:` URI with well-formed percent escapes
/// and no escaped NUL.
fn parse(uri: &str) -> Result<Url, String> {
    // WHATWG parsing (the `url` crate) reads `file:relative` as
    // `file:///relative` and keeps a malformed `%zz` as it is; a host that
    // passes either has made a mistake, so both are refused here.
    let after_scheme = uri
        .get(..5)
        .filter(|s| s.eq_ignore_ascii_case("file:"))
        .map(|_| &uri[5..])
        .ok_or_else(|| format!("'{uri}' is not a file: URI"))?;
    if !after_scheme.starts_with('/') {
        return Err(format!("'{uri}' is not an absolute file URI"));
    }
    let b = uri.as_bytes();
    for (i, _) in uri.match_indices('%') {
        let ok = b
            .get(i + 1..i + 3)
            .is_some_and(|h| h.iter().all(u8::is_ascii_hexdigit));
        if !ok {
            return Err(format!("'{uri}' has a bad percent escape"));
        }
    }
    let url = Url::parse(uri).map_err(|e| format!("'{uri}' is not a valid URI ({e})"))?;
    if url.path().contains("%00") {
        return Err(format!("'{uri}' decodes to a path with NUL"));
    }
    Ok(url)
}

/// The Windows path of a `file:` URL: `C:\a\b` for `file:///C:/a/b` (also
/// `C|`), `\\host\share\a` for `file://host/share/a`. Segments are
/// percent-decoded and must be UTF-8 without `\` or NUL (either would change
/// which file is meant).
pub fn windows_path(url: &Url) -> Result<String, String> {
    let segments: Vec<String> = url
        .path_segments()
        .ok_or_else(|| format!("'{url}' has no path"))?
        .map(|s| {
            percent_encoding::percent_decode_str(s)
                .decode_utf8()
                .map(|c| c.into_owned())
                .map_err(|_| format!("'{url}' is not UTF-8"))
        })
        .collect::<Result<_, _>>()?;
    if segments.iter().any(|s| s.contains(['\\', '\0'])) {
        return Err(format!("'{url}' has a '\\' or NUL inside a path segment"));
    }
    match url
        .host_str()
        .filter(|h| !h.is_empty() && *h != "localhost")
    {
        Some(host) => {
            if segments.first().is_none_or(|s| s.is_empty()) {
                return Err(format!("'{url}' names a host but no share"));
            }
            Ok(format!(r"\\{host}\{}", segments.join(r"\")))
        }
        None => {
            let drive = segments.first().map(String::as_bytes);
            match drive {
                Some([d, b':' | b'|']) if d.is_ascii_alphabetic() => {
                    let rest = &segments[1..];
                    // `file:///C:` alone means the drive's root.
                    Ok(format!("{}:\\{}", *d as char, rest.join(r"\")))
                }
                _ => Err(format!("'{url}' has no drive letter (file:///C:/...)")),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Result<String, String> {
        resource_uri_to_path(s).map(|p| p.to_string_lossy().into_owned())
    }

    fn win(s: &str) -> Result<String, String> {
        windows_path(&parse(s)?)
    }

    #[test]
    #[cfg(not(windows))]
    fn unix_forms() {
        assert_eq!(
            p("file:///tmp/a%20b/resources").unwrap(),
            "/tmp/a b/resources"
        );
        assert_eq!(p("file:/tmp/x/").unwrap(), "/tmp/x/");
        assert_eq!(p("file://localhost/tmp/x").unwrap(), "/tmp/x");
        assert_eq!(p("file:///t%C3%A9st").unwrap(), "/tést");
        assert_eq!(p("FILE:///tmp/x").unwrap(), "/tmp/x");
        assert!(p("file://server/share").is_err());
    }

    #[test]
    fn refused_everywhere() {
        for bad in [
            "http://example.org/x",
            "file:relative",
            "file:///bad%zz",
            "file:///trunc%2",
            "file:///nul%00",
            "/plain/path",
            "",
            "C:\\Users\\x",
        ] {
            assert!(p(bad).is_err(), "{bad}");
            assert!(win(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn windows_drive_letters() {
        assert_eq!(
            win("file:///C:/Users/x/AppData/Local/Temp/fmu/resources").unwrap(),
            r"C:\Users\x\AppData\Local\Temp\fmu\resources"
        );
        assert_eq!(win("file:///C:/Users/x/res/").unwrap(), r"C:\Users\x\res\");
        assert_eq!(win("file:/d:/a%20b/r%C3%A9s").unwrap(), r"d:\a b\rés");
        assert_eq!(win("file:///C|/tmp").unwrap(), r"C:\tmp");
        assert_eq!(win("file://localhost/C:/tmp").unwrap(), r"C:\tmp");
        assert_eq!(win("file:///Z:/tmp/fmu").unwrap(), r"Z:\tmp\fmu");
        assert_eq!(win("file:///C:/").unwrap(), r"C:\");
        // no drive, or an escaped backslash that would change the path
        assert!(win("file:///tmp/x").is_err());
        assert!(win("file:///C:/a%5Cb").is_err());
        assert!(win("file:///CD:/x").is_err());
    }

    #[test]
    fn windows_unc_paths() {
        assert_eq!(
            win("file://server/share/fmu/resources").unwrap(),
            r"\\server\share\fmu\resources"
        );
        assert_eq!(
            win("file://fs01.example.org/s%20x/r").unwrap(),
            r"\\fs01.example.org\s x\r"
        );
        assert!(win("file://server/").is_err());
    }
}
