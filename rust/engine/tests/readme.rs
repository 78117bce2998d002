//! The README's parameter table is the one `photonbake parameters` prints: generated from the
//! engine's table, never edited by hand.

#[test]
fn the_readme_parameter_table_is_generated_from_the_engine() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let (begin, end) = ("<!-- parameters:begin -->\n", "<!-- parameters:end -->");
    let start = readme.find(begin).expect("README has the parameters:begin marker") + begin.len();
    let stop = readme[start..].find(end).expect("README has the parameters:end marker") + start;
    let table = photonbake::settings::doc::markdown_table();
    assert!(
        readme[start..stop] == table,
        "README.md's parameter table is stale; replace it with the output of `photonbake parameters`:\n{table}"
    );
}
