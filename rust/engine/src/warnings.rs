//! Warnings a person can read on a level of a hundred objects: the same warning about many
//! objects becomes one line that names the first in full and lists the others.

/// Warnings of one kind about more than this many objects are folded into one line.
pub const FOLD_ABOVE: usize = 3;
/// Names listed in a folded line after the first one.
const NAMES_LISTED: usize = 4;

/// `subject 'name': message`, the form every warning about one object takes.
struct Parsed<'a> {
    subject: &'a str,
    name: &'a str,
    /// The message with its numbers blanked: warnings that differ only in figures are alike.
    kind: String,
}

fn parse(w: &str) -> Option<Parsed<'_>> {
    let (subject, rest) = w.split_once(" '")?;
    if subject.is_empty() || !subject.chars().all(|c| c.is_ascii_lowercase() || c == ' ') {
        return None;
    }
    let (name, message) = rest.split_once("': ")?;
    let mut kind = String::with_capacity(message.len());
    for c in message.chars() {
        if !c.is_ascii_digit() {
            kind.push(c);
        } else if !kind.ends_with('#') {
            kind.push('#');
        }
    }
    Some(Parsed { subject, name, kind })
}

fn plural(subject: &str) -> String {
    if subject.ends_with("sh") || subject.ends_with('s') || subject.ends_with('x') {
        format!("{subject}es")
    } else {
        format!("{subject}s")
    }
}

/// The first few of `names` (a warning's list of objects), with "…" when there are more.
pub fn name_list(names: &[&str]) -> String {
    let mut listed: Vec<&str> = names.iter().take(NAMES_LISTED).copied().collect();
    if names.len() > NAMES_LISTED {
        listed.push("…");
    }
    listed.join(", ")
}

/// Folds every group of more than [`FOLD_ABOVE`] alike warnings (same subject, same message
/// but for its numbers) into its first one, followed by how many more objects it concerns and
/// their names; other warnings are kept as they are. Order: by each group's first warning.
pub fn fold(warnings: Vec<String>) -> Vec<String> {
    let parsed: Vec<Option<Parsed>> = warnings.iter().map(|w| parse(w)).collect();
    let key = |i: usize| parsed[i].as_ref().map(|p| (p.subject, p.kind.as_str()));
    let mut out = Vec::new();
    let mut taken = vec![false; warnings.len()];
    for i in 0..warnings.len() {
        if taken[i] {
            continue;
        }
        let alike: Vec<usize> = match key(i) {
            Some(k) => (i..warnings.len()).filter(|&j| !taken[j] && key(j) == Some(k)).collect(),
            None => vec![i],
        };
        alike.iter().for_each(|&j| taken[j] = true);
        if alike.len() <= FOLD_ABOVE {
            out.extend(alike.iter().map(|&j| warnings[j].clone()));
            continue;
        }
        let others = &alike[1..];
        let names: Vec<&str> = others.iter().map(|&j| parsed[j].as_ref().map_or("", |p| p.name)).collect();
        let subject = parsed[i].as_ref().map_or("", |p| p.subject);
        out.push(format!("{} (and {} more {} alike: {})", warnings[i], others.len(), plural(subject), name_list(&names)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn many_alike_warnings_become_one_line_and_the_rest_stay() {
        let mut w: Vec<String> = (0..103).map(|i| format!("mesh 'm{i:03}': no lightmap UVs; unwrapped with xatlas into {} chart(s), {i}×{i} texels", i + 1)).collect();
        w.insert(1, "material 'stone': rough glass (roughness 0.5) is approximated as smooth glass".into());
        w.push("mesh 'm007': dropped 2 degenerate triangle(s) of 90".into());
        w.push("the scene has no lights".into());
        let f = fold(w);
        assert_eq!(f.len(), 4, "{f:#?}");
        assert_eq!(
            f[0],
            "mesh 'm000': no lightmap UVs; unwrapped with xatlas into 1 chart(s), 0×0 texels (and 102 more meshes alike: m001, m002, m003, m004, …)"
        );
        assert_eq!(f[1], "material 'stone': rough glass (roughness 0.5) is approximated as smooth glass");
        assert!(f[2].starts_with("mesh 'm007': dropped 2"));
        assert_eq!(f[3], "the scene has no lights");
    }

    #[test]
    fn a_few_alike_warnings_are_kept_whole() {
        let w: Vec<String> = (0..FOLD_ABOVE).map(|i| format!("object 'o{i}': has no faces")).collect();
        assert_eq!(fold(w.clone()), w);
    }
}
