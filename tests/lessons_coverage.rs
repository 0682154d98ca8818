//! Every section heading of the seed's teaching chapters maps to a place in the lessons
//! (`lessons/README.md`); every place named there must exist.

use std::path::Path;

#[test]
fn every_coverage_place_exists() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons");
    let map = std::fs::read_to_string(dir.join("README.md")).expect("lessons/README.md");
    let mut checked = 0;
    let mut missing = Vec::new();
    for (n, line) in map.lines().enumerate() {
        if !line.starts_with('|') {
            continue;
        }
        for word in line.split(|c: char| {
            c.is_whitespace() || c == '|' || c == '`' || c == '(' || c == ')' || c == ','
        }) {
            if word == "papers.toml" {
                checked += 1;
                continue;
            }
            let Some((file, anchor)) = word.split_once(".md#") else {
                continue;
            };
            let file = format!("{file}.md");
            let Ok(text) = std::fs::read_to_string(dir.join(&file)) else {
                missing.push(format!("line {}: no lesson {file}", n + 1));
                continue;
            };
            let scan = spinup::lessons::scan_lesson(&text);
            if !scan.headings.iter().any(|h| h.slug == anchor) {
                missing.push(format!("line {}: {file} has no heading #{anchor}", n + 1));
            }
            checked += 1;
        }
    }
    assert!(
        checked > 150,
        "only {checked} places found in lessons/README.md"
    );
    assert!(
        missing.is_empty(),
        "coverage map points at missing places:\n{}",
        missing.join("\n")
    );
}
