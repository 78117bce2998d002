//! Object names to file names (DESIGN.md): characters outside `[A-Za-z0-9._-]` become `_`, at
//! most 100 characters, `-2`, `-3`… on collisions (compared case-insensitively, as some file
//! systems do). The result never holds a path separator, so a file never lands outside its
//! directory.

use std::collections::HashSet;

pub const MAX_NAME: usize = 100;

/// The safe form of one name (before collision numbering).
pub fn safe_name(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '_' || c == '-' { c } else { '_' })
        .take(MAX_NAME)
        .collect();
    if s.is_empty() {
        s.push_str("object");
    }
    s
}

/// Safe, unique names for a list of object names, in order.
pub fn safe_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut seen: HashSet<String> = HashSet::new();
    let mut out = Vec::new();
    for n in names {
        let base = safe_name(n);
        let mut candidate = base.clone();
        let mut k = 2;
        while seen.contains(&candidate.to_ascii_lowercase()) {
            let suffix = format!("-{k}");
            let keep = MAX_NAME.saturating_sub(suffix.len()).min(base.len());
            candidate = format!("{}{suffix}", &base[..keep]);
            k += 1;
        }
        seen.insert(candidate.to_ascii_lowercase());
        out.push(candidate);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_safe_and_unique() {
        let n = safe_names(["Room", "../../etc/passwd", "a b/c", "room", "Room", "", &"x".repeat(300)]);
        assert_eq!(n[0], "Room");
        assert_eq!(n[1], ".._.._etc_passwd");
        assert_eq!(n[2], "a_b_c");
        assert_eq!(n[3], "room-2");
        assert_eq!(n[4], "Room-3");
        assert_eq!(n[5], "object");
        assert_eq!(n[6].len(), 100);
        for s in &n {
            assert!(!s.contains('/') && !s.contains('\\'));
        }
        // Unicode is replaced, not truncated mid-character.
        assert_eq!(safe_name("Lampe_č1"), "Lampe__1");
    }
}
