//! The house rules of ARCHITECTURE.md that the compiler does not check: no file imports a
//! file that imports it back, the spine and the binary stay free of the heavy crates, and
//! every workspace member has its line in the layer table.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `a/b.rs` or `a/b/mod.rs` → `a::b`; `lib.rs`/`main.rs` → the crate root, "".
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
    if parts.last().is_some_and(|l| l == "mod" || l == "lib" || l == "main") {
        parts.pop();
    }
    parts.join("::")
}

/// The modules of `src` each file's code (not its comments) names through `crate::`.
fn imports(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeMap<String, PathBuf> = files.iter().map(|f| (module_of(src, f), f.clone())).collect();
    let mut graph = BTreeMap::new();
    for (m, f) in &modules {
        let mut deps = BTreeSet::new();
        for line in std::fs::read_to_string(f).unwrap().lines() {
            let code = line.trim_start();
            if code.starts_with("//") {
                continue;
            }
            for (i, _) in code.match_indices("crate::") {
                let path: String =
                    code[i + 7..].chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':').collect();
                let parts: Vec<&str> = path.split("::").filter(|p| !p.is_empty()).collect();
                let target = (1..=parts.len()).rev().map(|k| parts[..k].join("::")).find(|c| modules.contains_key(c));
                if let Some(t) = target
                    && &t != m
                    && !m.starts_with(&format!("{t}::"))
                    && !t.starts_with(&format!("{m}::"))
                    && !m.is_empty()
                {
                    deps.insert(t);
                }
            }
        }
        graph.insert(m.clone(), deps);
    }
    graph
}

fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        g: &BTreeMap<String, BTreeSet<String>>,
        u: &str,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(u.to_string(), 1);
        stack.push(u.to_string());
        for v in g.get(u).into_iter().flatten() {
            match state.get(v) {
                Some(1) => {
                    let at = stack.iter().position(|s| s == v).unwrap_or(0);
                    let mut c = stack[at..].to_vec();
                    c.push(v.clone());
                    return Some(c);
                }
                None => {
                    if let Some(c) = visit(g, v, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(u.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        if !state.contains_key(m)
            && let Some(c) = visit(graph, m, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

fn members() -> Vec<String> {
    let text = std::fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    v["workspace"]["members"].as_array().unwrap().iter().map(|m| m.as_str().unwrap().to_string()).collect()
}

#[test]
fn no_file_imports_a_file_that_imports_it_back() {
    for m in members() {
        let src = root().join(&m).join("src");
        if let Some(c) = find_cycle(&imports(&src)) {
            panic!("{m}: import circle {}", c.join(" -> "));
        }
    }
}

#[test]
fn the_cycle_finder_finds_a_circle() {
    let g: BTreeMap<String, BTreeSet<String>> =
        [("a".to_string(), BTreeSet::from(["b".to_string()])), ("b".to_string(), BTreeSet::from(["a".to_string()]))]
            .into();
    assert_eq!(find_cycle(&g), Some(vec!["a".into(), "b".into(), "a".into()]));
}

fn lines(dir: &Path) -> usize {
    let mut files = Vec::new();
    rust_files(dir, &mut files);
    files.iter().map(|f| std::fs::read_to_string(f).unwrap().lines().count()).sum()
}

fn dependencies(member: &str) -> BTreeSet<String> {
    let text = std::fs::read_to_string(root().join(member).join("Cargo.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    v.get("dependencies").and_then(|d| d.as_table()).map(|t| t.keys().cloned().collect()).unwrap_or_default()
}

#[test]
fn the_spine_and_the_binary_stay_small_and_free_of_heavy_crates() {
    let spine = dependencies("actors");
    for heavy in ["axum", "tower-http", "c3dio", "csv", "candle-core", "safetensors"] {
        assert!(!spine.contains(heavy), "actors depends on {heavy}");
    }
    let binary = dependencies("cli");
    for heavy in ["axum", "candle-core", "candle-nn", "kameo", "c3dio"] {
        assert!(!binary.contains(heavy), "cli depends on {heavy}");
    }
    assert!(lines(&root().join("actors/src")) <= 1800, "actors/src has {} lines", lines(&root().join("actors/src")));
    assert!(lines(&root().join("cli/src")) <= 2500, "cli/src has {} lines", lines(&root().join("cli/src")));
}

#[test]
fn every_member_has_a_line_in_the_layer_table_and_config_holds_data_only() {
    let arch = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    for m in members() {
        assert!(arch.contains(&format!("(`{m}/`)")), "ARCHITECTURE.md has no line for {m}/");
    }
    assert!(!root().join("config/Cargo.toml").exists() && !root().join("config/src").exists());
}

/// The layer table's crate folders, top row first.
fn table_order(arch: &str) -> Vec<String> {
    arch.lines()
        .filter(|l| l.starts_with("| ") && l.contains("(`"))
        .filter_map(|l| {
            let folder = l.split("(`").nth(1)?.split("/`)").next()?;
            Some(folder.to_string())
        })
        .collect()
}

#[test]
fn a_crate_depends_only_on_crates_in_the_rows_above_it() {
    let arch = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let order = table_order(&arch);
    let folder_of = |package: &str| -> Option<String> {
        members().into_iter().find(|m| {
            let text = std::fs::read_to_string(root().join(m).join("Cargo.toml")).unwrap();
            let v: toml::Value = toml::from_str(&text).unwrap();
            v["package"]["name"].as_str() == Some(package)
        })
    };
    for (row, member) in order.iter().enumerate() {
        for dep in dependencies(member).iter().filter(|d| d.starts_with("stretchcap")) {
            let Some(folder) = folder_of(dep) else { panic!("{member} depends on {dep}, which is no member") };
            let at = order.iter().position(|f| *f == folder).unwrap();
            assert!(at < row, "{member}/ (row {row}) depends on {folder}/ (row {at}), which is not above it");
        }
    }
}

#[test]
fn the_table_reader_reads_folders_in_order() {
    let t = "| layer | crate (folder) | job |\n|---|---|---|\n| data | `a` (`a/`) | x |\n| pure | `b` (`bee/`) | y |\n";
    assert_eq!(table_order(t), vec!["a".to_string(), "bee".to_string()]);
}
