//! The crate's top-level modules form a DAG (issue 13): each module's source (a file, or a
//! folder with everything under it) is read for the paths it uses (`crate::m`) in code, not in
//! comments; the graph of those uses must have no cycle, and the request (`scenario`) and the
//! CSV table (`csv`) use nothing else of the crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

fn sources(dir: &Path, out: &mut Vec<String>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(std::fs::read_to_string(&p).unwrap());
        }
    }
}

/// The top-level modules each top-level module of `src/` uses.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut modules = BTreeMap::new();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        if name == "lib" || name == "bin" {
            continue;
        }
        let mut texts = vec![];
        if p.is_dir() {
            sources(&p, &mut texts);
        } else {
            texts.push(std::fs::read_to_string(&p).unwrap());
        }
        modules.insert(name, texts);
    }
    let names: BTreeSet<String> = modules.keys().cloned().collect();
    modules
        .into_iter()
        .map(|(name, texts)| {
            let mut uses = BTreeSet::new();
            for text in &texts {
                for line in text.lines() {
                    let code = line.split("//").next().unwrap();
                    for (i, _) in code.match_indices("crate::") {
                        let rest = &code[i + "crate::".len()..];
                        let m: String = rest
                            .chars()
                            .take_while(|c| c.is_alphanumeric() || *c == '_')
                            .collect();
                        // `crate::` inside a longer name (`primo_crate::`) is not a path.
                        let before = code[..i].chars().last();
                        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                            continue;
                        }
                        if m != name && names.contains(&m) {
                            uses.insert(m);
                        }
                    }
                }
            }
            (name, uses)
        })
        .collect()
}

#[test]
fn top_level_modules_form_a_dag() {
    let g = graph();
    assert!(g.len() >= 8, "found only {:?}", g.keys());
    // Kahn's algorithm: repeatedly remove a module that uses nothing left.
    let mut left = g.clone();
    let mut order = vec![];
    while let Some(m) = left
        .iter()
        .find(|(_, uses)| uses.iter().all(|u| !left.contains_key(u)))
        .map(|(m, _)| m.clone())
    {
        left.remove(&m);
        order.push(m);
    }
    assert!(
        left.is_empty(),
        "a cycle among {:?} (each with what it uses: {left:?})",
        left.keys()
    );
    eprintln!("dependency order: {}", order.join(" < "));
}

#[test]
fn the_request_and_the_table_depend_on_nothing_else() {
    let g = graph();
    for m in ["scenario", "csv"] {
        assert_eq!(g[m], BTreeSet::new(), "{m} uses {:?}", g[m]);
    }
}
