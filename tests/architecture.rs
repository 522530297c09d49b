//! The house rules, checked on the sources: every module of `src/` sits on a floor, imports run
//! only down or sideways (never up), and there is no import circle — neither between top-level
//! modules nor between the submodules of one. The module-dependency listing that `docs/design.md`
//! shows is printed by `cargo test --release --test architecture -- --nocapture`.
//!
//! Imports are read from the text: `use` trees and inline `crate::…`, `super::…` and (in the
//! binary) `mechatlas::…` paths, with comments, strings and `#[cfg(test)]` modules left out —
//! tests may reach anywhere.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The floors, bottom first. A module may import from its own floor or a lower one.
const FLOORS: &[(&str, &[&str])] = &[
    ("ground floor: shared vocabulary", &["core"]),
    ("data and exact primitives", &["image", "mesh", "curves", "delaunay3", "io"]),
    ("geometry", &["geometry"]),
    ("meshers and inference", &["mesher", "inference", "summary", "atlas"]),
    ("simulator, synthetic imaging, pictures, the infer run", &["sim", "synth", "render", "run"]),
    ("the study", &["study"]),
    ("the CLI and the bindings", &["cli", "python"]),
];

fn floor_of(top: &str) -> Option<usize> {
    FLOORS.iter().position(|(_, mods)| mods.contains(&top))
}

/// A module path below the crate root, e.g. `["inference", "tensions"]`; the root itself is empty.
type ModPath = Vec<String>;

struct Source {
    module: ModPath,
    is_mod_rs: bool,
    in_binary: bool,
    text: String,
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).expect("read src/").map(|e| e.expect("dir entry").path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Removes comments, string and char literals (keeping line structure irrelevant), so that paths
/// named in docs or messages are not taken for imports.
fn strip(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && i + 1 < b.len() && b[i + 1] == b'/' {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && i + 1 < b.len() && b[i + 1] == b'*' {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && i + 1 < b.len() && b[i + 1] == b'*' {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && i + 1 < b.len() && b[i + 1] == b'/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if b[i] == b'r' && i + 1 < b.len() && (b[i + 1] == b'"' || b[i + 1] == b'#') && (i == 0 || !is_ident(b[i - 1])) {
            // raw string r"…" or r#"…"#
            let mut j = i + 1;
            let mut hashes = 0;
            while j < b.len() && b[j] == b'#' {
                hashes += 1;
                j += 1;
            }
            if j < b.len() && b[j] == b'"' {
                j += 1;
                loop {
                    if j >= b.len() {
                        break;
                    }
                    if b[j] == b'"' && b[j + 1..].iter().take(hashes).filter(|&&c| c == b'#').count() == hashes {
                        j += 1 + hashes;
                        break;
                    }
                    j += 1;
                }
                out.push_str("\"\"");
                i = j;
            } else {
                out.push('r');
                i += 1;
            }
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && i + 2 < b.len() && (b[i + 2] == b'\'' || b[i + 1] == b'\\') {
            // a char literal ('x' or '\n'); lifetimes ('a) are left alone
            i += 1;
            while i < b.len() && b[i] != b'\'' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("' '");
        } else {
            let ch = text[i..].chars().next().expect("char boundary");
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    out
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The text before the first `#[cfg(test)]` item: unit-test modules sit at the end of a file.
fn without_tests(text: &str) -> &str {
    text.find("#[cfg(test)]").map_or(text, |k| &text[..k])
}

/// Every path that starts with `crate`, `super` or (binary) `mechatlas`, with `use` groups
/// `{a, b::{c, d}}` expanded.
fn paths(text: &str, in_binary: bool) -> Vec<Vec<String>> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if is_ident(b[i]) && (i == 0 || !(is_ident(b[i - 1]) || b[i - 1] == b':')) {
            let start = i;
            while i < b.len() && is_ident(b[i]) {
                i += 1;
            }
            let word = &text[start..i];
            if word == "crate" || word == "super" || (in_binary && word == "mechatlas") {
                let mut prefix = vec![word.to_string()];
                parse_tail(text, &mut i, &mut prefix, &mut out);
            }
        } else {
            i += 1;
        }
    }
    out
}

fn skip_ws(b: &[u8], i: &mut usize) {
    while *i < b.len() && b[*i].is_ascii_whitespace() {
        *i += 1;
    }
}

/// After a path segment: `::ident…`, `::{…}`, or the end of the path.
fn parse_tail(text: &str, i: &mut usize, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    let b = text.as_bytes();
    loop {
        let save = *i;
        skip_ws(b, i);
        if *i + 1 < b.len() && b[*i] == b':' && b[*i + 1] == b':' {
            *i += 2;
            skip_ws(b, i);
            if *i < b.len() && b[*i] == b'{' {
                *i += 1;
                loop {
                    skip_ws(b, i);
                    if *i >= b.len() {
                        return;
                    }
                    if b[*i] == b'}' {
                        *i += 1;
                        return;
                    }
                    if b[*i] == b',' {
                        *i += 1;
                        continue;
                    }
                    let start = *i;
                    while *i < b.len() && (is_ident(b[*i]) || b[*i] == b'*') {
                        *i += 1;
                    }
                    if start == *i {
                        *i += 1;
                        continue;
                    }
                    let mut branch = prefix.clone();
                    branch.push(text[start..*i].to_string());
                    parse_tail(text, i, &mut branch, out);
                    // `as name` after a branch
                    skip_ws(b, i);
                    if text[*i..].starts_with("as ") {
                        *i += 3;
                        skip_ws(b, i);
                        while *i < b.len() && is_ident(b[*i]) {
                            *i += 1;
                        }
                    }
                }
            }
            let start = *i;
            while *i < b.len() && (is_ident(b[*i]) || b[*i] == b'*') {
                *i += 1;
            }
            if start == *i {
                out.push(prefix.clone());
                return;
            }
            prefix.push(text[start..*i].to_string());
        } else {
            *i = save;
            out.push(prefix.clone());
            return;
        }
    }
}

struct Graph {
    /// module → modules it imports (resolved to the longest existing module prefix).
    edges: BTreeMap<ModPath, BTreeSet<ModPath>>,
}

fn build() -> Graph {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    collect(&root, &mut files);
    let mut sources = Vec::new();
    for p in &files {
        let rel = p.strip_prefix(&root).expect("under src");
        let mut parts: Vec<String> = rel.with_extension("").iter().map(|s| s.to_string_lossy().into_owned()).collect();
        let is_mod_rs = parts.last().is_some_and(|s| s == "mod");
        if is_mod_rs {
            parts.pop();
        }
        let in_binary = parts.first().is_some_and(|s| s == "cli" || s == "main");
        if parts == ["lib"] || parts == ["main"] {
            parts.clear();
        }
        let text = std::fs::read_to_string(p).expect("read source");
        sources.push(Source { module: parts, is_mod_rs, in_binary, text });
    }
    let known: BTreeSet<ModPath> = sources.iter().map(|s| s.module.clone()).collect();
    let mut edges: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    for s in &sources {
        let stripped = strip(&s.text);
        let body = without_tests(&stripped);
        let entry = edges.entry(s.module.clone()).or_default();
        for path in paths(body, s.in_binary) {
            let mut target: ModPath = Vec::new();
            let mut segs = path.iter();
            match segs.next().map(String::as_str) {
                Some("crate") | Some("mechatlas") => {}
                Some("super") => {
                    // `super` of foo/bar.rs and of foo/bar/mod.rs is foo.
                    let _ = s.is_mod_rs;
                    target = s.module[..s.module.len().saturating_sub(1)].to_vec();
                }
                _ => continue,
            }
            let mut rest: Vec<String> = segs.cloned().collect();
            while rest.first().is_some_and(|x| x == "super") {
                target.pop();
                rest.remove(0);
            }
            target.extend(rest);
            let resolved = (0..=target.len()).rev().map(|k| target[..k].to_vec()).find(|m| known.contains(m));
            if let Some(m) = resolved
                && m != s.module
                && !m.is_empty()
            {
                entry.insert(m);
            }
        }
    }
    Graph { edges }
}

/// Strongly connected components with more than one member (Tarjan).
fn circles(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct State<'a> {
        g: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<String, usize>,
        low: BTreeMap<String, usize>,
        stack: Vec<String>,
        on: BTreeSet<String>,
        next: usize,
        out: Vec<Vec<String>>,
    }
    fn visit(st: &mut State, v: &str) {
        st.index.insert(v.into(), st.next);
        st.low.insert(v.into(), st.next);
        st.next += 1;
        st.stack.push(v.into());
        st.on.insert(v.into());
        let succ: Vec<String> = st.g.get(v).map(|s| s.iter().cloned().collect()).unwrap_or_default();
        for w in succ {
            if !st.index.contains_key(&w) {
                visit(st, &w);
                let lw = st.low[&w];
                let lv = st.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if st.on.contains(&w) {
                let iw = st.index[&w];
                let lv = st.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if st.low[v] == st.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = st.stack.pop().expect("on stack");
                st.on.remove(&w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                st.out.push(comp);
            }
        }
    }
    let mut st = State { g, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on: BTreeSet::new(), next: 0, out: Vec::new() };
    for v in g.keys() {
        if !st.index.contains_key(v) {
            visit(&mut st, v);
        }
    }
    st.out
}

/// Top-level module graph: `a → b` when a file under `a` imports from `b` (a ≠ b).
fn top_level(graph: &Graph) -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (a, bs) in &graph.edges {
        let Some(ta) = a.first() else { continue };
        for b in bs {
            if b[0] != *ta {
                g.entry(ta.clone()).or_default().insert(b[0].clone());
            }
        }
        g.entry(ta.clone()).or_default();
    }
    g
}

/// Inside one top-level module `t`: its submodules (`t/x`, files and folders below merged) and
/// `t` itself (its `mod.rs`); the parent's imports of its children (declarations and
/// re-exports) are not edges.
fn within(graph: &Graph, t: &str) -> BTreeMap<String, BTreeSet<String>> {
    let name = |m: &ModPath| if m.len() == 1 { m[0].clone() } else { format!("{}/{}", m[0], m[1]) };
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (a, bs) in &graph.edges {
        if a.first().is_none_or(|x| x != t) {
            continue;
        }
        for b in bs {
            if b.first().is_none_or(|x| x != t) {
                continue;
            }
            let (na, nb) = (name(a), name(b));
            if na != nb && a.len() > 1 {
                g.entry(na).or_default().insert(nb);
            }
        }
    }
    g
}

#[test]
fn imports_run_down_the_floors_and_never_in_circles() {
    let graph = build();
    let top = top_level(&graph);
    let mut problems = Vec::new();
    println!("module-dependency listing (top level, floor: module → what it imports):");
    for (a, bs) in &top {
        let fa = floor_of(a);
        println!("  {}: {a} → {}", fa.map_or("?".into(), |f| f.to_string()), bs.iter().cloned().collect::<Vec<_>>().join(", "));
        match fa {
            None => problems.push(format!("module `{a}` is on no floor: add it to FLOORS in tests/architecture.rs")),
            Some(fa) => {
                for b in bs {
                    match floor_of(b) {
                        Some(fb) if fb > fa => problems.push(format!("`{a}` (floor {fa}) imports `{b}` from the higher floor {fb}")),
                        None => problems.push(format!("module `{b}` is on no floor")),
                        _ => {}
                    }
                }
            }
        }
    }
    for c in circles(&top) {
        problems.push(format!("import circle between top-level modules: {}", c.join(" ↔ ")));
    }
    let tops: BTreeSet<String> = top.keys().cloned().collect();
    for t in &tops {
        for c in circles(&within(&graph, t)) {
            problems.push(format!("import circle inside `{t}`: {}", c.join(" ↔ ")));
        }
    }
    assert!(problems.is_empty(), "house rules broken:\n  {}", problems.join("\n  "));
}

#[test]
fn the_reader_finds_grouped_and_relative_imports() {
    // The scanner itself, on a hand-written file: what it must and must not take for imports.
    let text = r#"
        use super::{a::{B, C}, d};
        use crate::mesh::{Label, topology::Topology as T};
        // use crate::study::not_an_import;
        let s = "crate::sim::not_an_import";
        let x = crate::geometry::cell_volume(&m);
    "#;
    let found: BTreeSet<String> = paths(&strip(text), false).into_iter().map(|p| p.join("::")).collect();
    let want: BTreeSet<String> = ["super::a::B", "super::a::C", "super::d", "crate::mesh::Label", "crate::mesh::topology::Topology", "crate::geometry::cell_volume"]
        .into_iter()
        .map(String::from)
        .collect();
    assert_eq!(found, want);
    let mut g = BTreeMap::new();
    g.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    g.insert("b".to_string(), BTreeSet::from(["c".to_string()]));
    g.insert("c".to_string(), BTreeSet::from(["a".to_string()]));
    g.insert("d".to_string(), BTreeSet::from(["a".to_string()]));
    assert_eq!(circles(&g), vec![vec!["a".to_string(), "b".to_string(), "c".to_string()]]);
}
