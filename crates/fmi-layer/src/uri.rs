//! Resource locations as importers send them: `file:/p`, `file:///p`, `file:////p`,
//! `file://localhost/p`, with or without a trailing slash, percent-encoded.

use std::path::PathBuf;

/// The local directory a `file:` URI names, or `None` for other schemes.
pub fn file_uri_to_path(uri: &str) -> Option<PathBuf> {
    let rest = uri
        .strip_prefix("file:")
        .or_else(|| uri.strip_prefix("FILE:"))?;
    let rest = rest.strip_prefix("//localhost").unwrap_or(rest);
    // Collapse any run of leading slashes (file:/, file:///, file:////) to one.
    let trimmed = rest.trim_start_matches('/');
    let decoded = percent_decode(trimmed)?;
    let mut path = String::with_capacity(decoded.len() + 1);
    path.push('/');
    path.push_str(&decoded);
    while path.len() > 1 && path.ends_with('/') {
        path.pop();
    }
    Some(PathBuf::from(path))
}

fn percent_decode(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_importers_send() {
        let want = PathBuf::from("/tmp/my fmu/resources");
        for uri in [
            "file:/tmp/my%20fmu/resources",
            "file:///tmp/my%20fmu/resources",
            "file:////tmp/my%20fmu/resources",
            "file:///tmp/my%20fmu/resources/",
            "file://localhost/tmp/my%20fmu/resources",
            "file:///tmp/my fmu/resources",
        ] {
            assert_eq!(file_uri_to_path(uri).as_ref(), Some(&want), "{uri}");
        }
    }

    #[test]
    fn bad_forms() {
        assert_eq!(file_uri_to_path("http://x/y"), None);
        assert_eq!(file_uri_to_path("file:///a%2"), None);
        assert_eq!(file_uri_to_path("file:///a%zz"), None);
    }
}
