//! Deterministic, content-derived GUIDs.

use sha2::{Digest, Sha256};

/// A GUID in UUID text form (`xxxxxxxx-xxxx-8xxx-yxxx-xxxxxxxxxxxx`, lower
/// case, no braces) derived from `bytes`: the first 16 bytes of their
/// SHA-256, with the RFC 9562 version nibble set to 8 ("custom") and the
/// variant bits to `10`. The same bytes always give the same GUID.
pub fn guid_from(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut b = [0u8; 16];
    b.copy_from_slice(&digest[..16]);
    b[6] = (b[6] & 0x0f) | 0x80;
    b[8] = (b[8] & 0x3f) | 0x80;
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_formatted() {
        let a = guid_from(b"hello");
        assert_eq!(a, guid_from(b"hello"));
        assert_ne!(a, guid_from(b"hello!"));
        assert_eq!(a.len(), 36);
        let parts: Vec<&str> = a.split('-').collect();
        assert_eq!(
            parts.iter().map(|p| p.len()).collect::<Vec<_>>(),
            [8, 4, 4, 4, 12]
        );
        assert!(parts[2].starts_with('8'));
        assert!(matches!(parts[3].as_bytes()[0], b'8' | b'9' | b'a' | b'b'));
        // SHA-256("hello") = 2cf24dba5fb0a30e26e83b2ac5b9e29e...
        assert_eq!(a, "2cf24dba-5fb0-830e-a6e8-3b2ac5b9e29e");
    }
}
