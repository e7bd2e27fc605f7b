//! The house by stage: data flows one way, read -> graph -> filter -> sample -> pipeline (and tiles), on
//! a GPU base that uses no stage. A module may name (`crate::...`) only modules of its own
//! rank or below; this test reads every source file and fails on a back-edge.

use std::path::Path;

/// Each top-level module of core and its rank: a module may use ranks up to its own.
const RANKS: &[(&str, u32)] = &[
    ("error", 0),
    ("gpu", 1),
    ("points", 2),
    ("kdtree", 2),
    ("generate", 2),
    ("io", 2),
    ("graph", 3),
    ("filter", 4),
    ("sample", 5),
    ("device", 6),
    ("pipeline", 7),
    ("tiles", 7),
    ("lod", 7),
    ("eval", 8),
];

fn rank(module: &str) -> Option<u32> {
    RANKS.iter().find(|(m, _)| *m == module).map(|&(_, r)| r)
}

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_module_uses_a_later_stage() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut back_edges = Vec::new();
    let mut checked = 0;
    for file in &files {
        let rel = file.strip_prefix(&src).expect("under src");
        let top = rel
            .components()
            .next()
            .expect("a component")
            .as_os_str()
            .to_string_lossy();
        let top = top.trim_end_matches(".rs");
        if top == "lib" {
            continue;
        }
        let own = rank(top).unwrap_or_else(|| panic!("{}: module `{top}` has no rank in RANKS", rel.display()));
        let text = std::fs::read_to_string(file).expect("read");
        for (line_no, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for (at, _) in code.match_indices("crate::") {
                let used: String = code[at + 7..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if let Some(r) = rank(&used) {
                    checked += 1;
                    if r > own {
                        back_edges.push(format!("{}:{}: {top} uses {used}", rel.display(), line_no + 1));
                    }
                }
            }
        }
    }
    assert!(checked > 100, "only {checked} crate:: paths found: is the scan broken?");
    assert!(back_edges.is_empty(), "back-edges:\n{}", back_edges.join("\n"));
}
