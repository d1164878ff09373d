//! `fmuResourceLocation` (a `file:` URI, FMI 2.0 §2.1.6) to a folder path, on Unix and Windows.
//!
//! Importers write this URI in several forms, and the Windows ones are not Unix paths with a
//! drive letter in front: `file:///C:/x/resources` names `C:\x\resources`, not `/C:/x/resources`.
//! The rules, with the operating system as a parameter so that both sets are tested anywhere:
//!
//! - the scheme `file:` (any case), then either an authority `//host` or a path directly
//!   (`file:/path`, and on Windows also `file:C:/path`);
//! - the host may be empty or `localhost` (the local machine); any other host is a UNC share
//!   `\\host\share\...` on Windows, and unreachable (`None`) on Unix;
//! - the path is percent-decoded (UTF-8; a malformed escape or a NUL is `None`);
//! - on Windows: `/` and `\` are both separators (written `\`), a drive is `C:` or the old `C|`
//!   (RFC 8089 E.2), with its leading slash dropped (`/C:/x` is `C:\x`), and `file:////host/share`
//!   (an empty authority before a UNC path) is the UNC path too;
//! - on Unix the path must be absolute.

use std::path::PathBuf;

/// Which file-name rules apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Os {
    Unix,
    Windows,
}

impl Os {
    /// The rules of the platform this binary runs on.
    pub const HOST: Os = if cfg!(windows) { Os::Windows } else { Os::Unix };
}

/// The folder named by `uri` on this platform.
pub fn resource_path(uri: &str) -> Option<PathBuf> {
    resolve(uri, Os::HOST).map(PathBuf::from)
}

/// The file path (in `os`'s notation) named by the `file:` URI `uri`, or `None` when it names no
/// local or reachable file.
pub fn resolve(uri: &str, os: Os) -> Option<String> {
    let scheme = uri.get(..5)?;
    if !scheme.eq_ignore_ascii_case("file:") {
        return None;
    }
    let rest = &uri[5..];
    let (host, path) = match rest.strip_prefix("//") {
        Some(after) => {
            let end = after
                .find(|c| c == '/' || (os == Os::Windows && c == '\\'))
                .unwrap_or(after.len());
            (&after[..end], &after[end..])
        }
        None => ("", rest),
    };
    let path = percent_decode(path)?;
    let local = host.is_empty() || host.eq_ignore_ascii_case("localhost");
    match os {
        Os::Unix => (local && path.starts_with('/')).then_some(path),
        Os::Windows => {
            let path = path.replace('/', "\\");
            if !local {
                let host = percent_decode(host)?;
                return unc(&host, &path);
            }
            if let Some(unc_path) = path.strip_prefix("\\\\") {
                // file:////host/share/...: the UNC path in the path part.
                let (host, path) = unc_path.split_at(unc_path.find('\\').unwrap_or(unc_path.len()));
                return unc(host, path);
            }
            let unrooted = path.strip_prefix('\\').unwrap_or(&path);
            match drive(unrooted) {
                Some((letter, after)) => {
                    Some(format!("{letter}:\\{}", after.trim_start_matches('\\')))
                }
                // A rooted path without drive: the root of the current drive.
                None if path.starts_with('\\') => Some(path),
                None => None,
            }
        }
    }
}

/// `\\host\share\...` from a host and a `\`-separated path that names at least the share.
fn unc(host: &str, path: &str) -> Option<String> {
    let share = path.trim_start_matches('\\');
    if host.is_empty() || share.is_empty() || host.contains(['\\', ':']) {
        return None;
    }
    Some(format!("\\\\{host}\\{share}"))
}

/// A drive letter at the start of `path` (`C:`, `C|`) followed by the end or a separator: the
/// letter and what follows the drive.
fn drive(path: &str) -> Option<(char, &str)> {
    let mut chars = path.chars();
    let letter = chars.next().filter(char::is_ascii_alphabetic)?;
    let colon = chars.next().filter(|c| *c == ':' || *c == '|')?;
    let after = &path[letter.len_utf8() + colon.len_utf8()..];
    (after.is_empty() || after.starts_with('\\')).then_some((letter, after))
}

/// `%XX` escapes decoded; `None` for a malformed escape, a NUL or bytes that are not UTF-8.
fn percent_decode(text: &str) -> Option<String> {
    let bytes = text.as_bytes();
    let mut decoded = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            if !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                return None;
            }
            decoded.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            decoded.push(bytes[i]);
            i += 1;
        }
    }
    if decoded.contains(&0) {
        return None;
    }
    String::from_utf8(decoded).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn windows(uri: &str) -> Option<String> {
        resolve(uri, Os::Windows)
    }

    fn unix(uri: &str) -> Option<String> {
        resolve(uri, Os::Unix)
    }

    #[test]
    fn unix_paths() {
        assert_eq!(
            unix("file:///tmp/a%20b/resources").as_deref(),
            Some("/tmp/a b/resources")
        );
        assert_eq!(unix("file:/tmp/r").as_deref(), Some("/tmp/r"));
        assert_eq!(unix("file://localhost/tmp/r").as_deref(), Some("/tmp/r"));
        assert_eq!(unix("FILE://LocalHost/tmp/r").as_deref(), Some("/tmp/r"));
        assert_eq!(
            unix("file:///tmp/%C3%A9t%C3%A9").as_deref(),
            Some("/tmp/été")
        );
        // A backslash is an ordinary file-name character on Unix.
        assert_eq!(unix("file:///tmp/a\\b").as_deref(), Some("/tmp/a\\b"));
        // On Unix a drive letter is just a folder name: the URI says what it says.
        assert_eq!(unix("file:///C:/x").as_deref(), Some("/C:/x"));
    }

    #[test]
    fn unix_rejects_what_names_no_local_file() {
        assert_eq!(unix("file://otherhost/tmp/r"), None);
        assert_eq!(unix("file://server/share/r"), None);
        assert_eq!(unix("http://x/y"), None);
        assert_eq!(unix("file:relative/path"), None);
        assert_eq!(unix("file:"), None);
        assert_eq!(unix("fil"), None);
        assert_eq!(unix("file:///bad%zz"), None);
        assert_eq!(unix("file:///bad%2"), None);
        assert_eq!(unix("file:///bad%+1"), None);
        assert_eq!(unix("file:///nul%00byte"), None);
        assert_eq!(unix("file:///not-utf8-%FF"), None);
    }

    #[test]
    fn windows_drive_letters() {
        let expected = Some("C:\\x\\resources");
        assert_eq!(windows("file:///C:/x/resources").as_deref(), expected);
        assert_eq!(windows("file:/C:/x/resources").as_deref(), expected);
        assert_eq!(
            windows("file://localhost/C:/x/resources").as_deref(),
            expected
        );
        assert_eq!(windows("file:///C|/x/resources").as_deref(), expected);
        assert_eq!(windows("file:C:/x/resources").as_deref(), expected);
        assert_eq!(windows("file:///C:\\x\\resources").as_deref(), expected);
        assert_eq!(
            windows("file:///c:/x/resources/").as_deref(),
            Some("c:\\x\\resources\\")
        );
        assert_eq!(windows("file:///D:").as_deref(), Some("D:\\"));
        assert_eq!(
            windows("file:///C:/Program%20Files/Model%23%25/resources").as_deref(),
            Some("C:\\Program Files\\Model#%\\resources")
        );
        assert_eq!(
            windows("file:///C:/Users/J%C3%BCrgen/resources").as_deref(),
            Some("C:\\Users\\Jürgen\\resources")
        );
    }

    #[test]
    fn windows_unc_shares() {
        let expected = Some("\\\\server\\share\\fmus\\resources");
        assert_eq!(
            windows("file://server/share/fmus/resources").as_deref(),
            expected
        );
        assert_eq!(
            windows("file:////server/share/fmus/resources").as_deref(),
            expected
        );
        assert_eq!(
            windows("file://server\\share\\fmus\\resources").as_deref(),
            expected
        );
        assert_eq!(
            windows("file://server/share%20x").as_deref(),
            Some("\\\\server\\share x")
        );
        // A host without a share names no folder.
        assert_eq!(windows("file://server"), None);
        assert_eq!(windows("file://server/"), None);
    }

    #[test]
    fn windows_rooted_paths_and_rejections() {
        assert_eq!(
            windows("file:///x/resources").as_deref(),
            Some("\\x\\resources")
        );
        assert_eq!(windows("file:relative/path"), None);
        assert_eq!(windows("file:///CD:/x"), Some("\\CD:\\x".into()));
        assert_eq!(windows("file:///1:/x"), Some("\\1:\\x".into()));
        assert_eq!(windows("file:///C:x"), Some("\\C:x".into()));
        assert_eq!(windows("file:///C:/bad%zz"), None);
        assert_eq!(windows("https://server/share"), None);
    }

    #[test]
    fn the_host_rules_are_the_platforms() {
        let path = resource_path(if cfg!(windows) {
            "file:///C:/x/resources"
        } else {
            "file:///x/resources"
        });
        let expected = if cfg!(windows) {
            "C:\\x\\resources"
        } else {
            "/x/resources"
        };
        assert_eq!(path, Some(PathBuf::from(expected)));
    }
}
