//! The crate's layers, read from its source: an edge a -> b for every `crate::b` path in a's
//! files (outside `#[cfg(test)]` modules and comments). No cycles between top-level modules, and
//! every edge points up the order that `src/lib.rs` states. Inside the layers, no two files
//! import each other: a file's paths (`crate::..`, `super::..`, a child module's) are read to the
//! module that holds what they name, through re-exports, and an edge between two modules neither
//! of which contains the other must not have its reverse.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The layers, top (depended on by everything) to bottom, as `src/lib.rs` documents them.
const LAYERS: &[&str] = &[
    "persist",
    "scenario",
    "sim",
    "agents",
    "analysis",
    "learn",
    "record",
    "experiment",
    "dashboard",
    "cli",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `text` without its `#[cfg(test)] mod .. { .. }` blocks and its `//` comments.
fn code_of(text: &str) -> String {
    let mut kept = String::new();
    let mut rest = text;
    while let Some(at) = rest.find("#[cfg(test)]") {
        let after = rest[at + "#[cfg(test)]".len()..].trim_start();
        // Only an inline `mod name { .. }` is cut here (`mod name;` is a file of its own).
        let inline_mod = after.starts_with("mod ")
            && after
                .find('{')
                .is_some_and(|b| after.find(';').is_none_or(|s| b < s));
        if !inline_mod {
            kept.push_str(&rest[..at + 1]);
            rest = &rest[at + 1..];
            continue;
        }
        kept.push_str(&rest[..at]);
        let open = at + rest[at..].find('{').unwrap();
        let mut depth = 0;
        let mut end = rest.len();
        for (i, c) in rest[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + i + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        rest = &rest[end..];
    }
    kept.push_str(rest);
    kept.lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n")
}

/// Top-level module names that `code` refers to as `crate::name` or inside `crate::{..}`.
fn referenced(code: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    let word = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            for item in group.split(',') {
                names.insert(word(item.trim()));
            }
        } else {
            names.insert(word(rest));
        }
    }
    names
}

fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<String> = fs::read_dir(src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter_map(|p| {
            let name = p.file_stem()?.to_str()?.to_string();
            (p.is_dir() || p.extension().is_some_and(|x| x == "rs")).then_some(name)
        })
        .filter(|n| n != "lib" && n != "main")
        .collect();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_str()
            .unwrap();
        let top = top.strip_suffix(".rs").unwrap_or(top).to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let code = code_of(&fs::read_to_string(&f).unwrap());
        for b in referenced(&code) {
            if b != top && modules.contains(&b) {
                edges.entry(top.clone()).or_default().insert(b);
            }
        }
    }
    edges
}

/// The strongly connected groups of two or more modules (Tarjan).
fn cycles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct Walk<'a> {
        edges: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<String, usize>,
        low: BTreeMap<String, usize>,
        stack: Vec<String>,
        found: Vec<Vec<String>>,
    }
    fn visit(w: &mut Walk<'_>, v: &str) {
        let i = w.index.len();
        w.index.insert(v.to_string(), i);
        w.low.insert(v.to_string(), i);
        w.stack.push(v.to_string());
        for u in w.edges.get(v).into_iter().flatten() {
            if !w.index.contains_key(u) {
                visit(w, u);
                let l = w.low[u].min(w.low[v]);
                w.low.insert(v.to_string(), l);
            } else if w.stack.contains(u) {
                let l = w.index[u].min(w.low[v]);
                w.low.insert(v.to_string(), l);
            }
        }
        if w.low[v] == w.index[v] {
            let mut group = Vec::new();
            loop {
                let u = w.stack.pop().unwrap();
                let done = u == v;
                group.push(u);
                if done {
                    break;
                }
            }
            if group.len() > 1 {
                group.sort();
                w.found.push(group);
            }
        }
    }
    let mut w = Walk {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        found: Vec::new(),
    };
    for v in edges.keys() {
        if !w.index.contains_key(v) {
            visit(&mut w, v);
        }
    }
    w.found
}

/// A token of Rust code, as far as paths need: a word, `::`, or one other character.
#[derive(Debug, Clone, PartialEq)]
enum Token {
    Word(String),
    Sep,
    Punct(char),
}

fn tokens(code: &str) -> Vec<Token> {
    let mut out = Vec::new();
    let chars: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_alphanumeric() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push(Token::Word(chars[start..i].iter().collect()));
            continue;
        }
        if c == ':' && chars.get(i + 1) == Some(&':') {
            out.push(Token::Sep);
            i += 2;
            continue;
        }
        if !c.is_whitespace() {
            out.push(Token::Punct(c));
        }
        i += 1;
    }
    out
}

/// A path as written, with the name it is known by where it is imported (`use a::B as C`).
#[derive(Debug, Clone)]
struct Written {
    segments: Vec<String>,
    alias: Option<String>,
}

/// Reads the path tree at `t[at..]` (`a::b::{c, d::*}` and the like) below `prefix` into `out`;
/// returns where it ends.
fn path_tree(t: &[Token], mut at: usize, prefix: &[String], out: &mut Vec<Written>) -> usize {
    let mut segments = prefix.to_vec();
    loop {
        match t.get(at) {
            Some(Token::Word(w)) => {
                segments.push(w.clone());
                at += 1;
                if t.get(at) == Some(&Token::Sep) {
                    at += 1;
                    continue;
                }
                let mut alias = None;
                if t.get(at) == Some(&Token::Word("as".into())) {
                    if let Some(Token::Word(a)) = t.get(at + 1) {
                        alias = Some(a.clone());
                    }
                    at += 2;
                }
                out.push(Written { segments, alias });
                return at;
            }
            Some(Token::Punct('{')) => {
                at += 1;
                while at < t.len() && t[at] != Token::Punct('}') {
                    let end = path_tree(t, at, &segments, out);
                    at = if end == at { at + 1 } else { end };
                    if t.get(at) == Some(&Token::Punct(',')) {
                        at += 1;
                    }
                }
                return at + 1;
            }
            Some(Token::Punct('*')) => {
                segments.push("*".into());
                out.push(Written {
                    segments,
                    alias: None,
                });
                return at + 1;
            }
            _ => {
                if segments.len() > prefix.len() {
                    out.push(Written {
                        segments,
                        alias: None,
                    });
                }
                return at;
            }
        }
    }
}

/// What one file's code names: every path starting at `crate`, `super`, `self` or one of
/// `children` (the file's own submodules), and which of them it re-exports (`pub use`).
struct Names {
    paths: Vec<Written>,
    reexports: Vec<Written>,
}

fn names_in(code: &str, children: &BTreeSet<String>) -> Names {
    let t = tokens(code);
    let mut names = Names {
        paths: Vec::new(),
        reexports: Vec::new(),
    };
    let starts = |w: &str| matches!(w, "crate" | "super" | "self") || children.contains(w);
    let mut at = 0;
    while at < t.len() {
        // `pub use`, `pub(crate) use`, ..: what the file re-exports.
        if t[at] == Token::Word("pub".into()) {
            let mut u = at + 1;
            if t.get(u) == Some(&Token::Punct('(')) {
                while u < t.len() && t[u] != Token::Punct(')') {
                    u += 1;
                }
                u += 1;
            }
            if t.get(u) == Some(&Token::Word("use".into())) {
                // Read again below as the paths it names.
                path_tree(&t, u + 1, &[], &mut names.reexports);
                at = u + 1;
                continue;
            }
        }
        let after_sep = at > 0 && t[at - 1] == Token::Sep;
        if let Token::Word(w) = &t[at] {
            if !after_sep && starts(w) && t.get(at + 1) == Some(&Token::Sep) {
                at = path_tree(&t, at, &[], &mut names.paths);
                continue;
            }
        }
        at += 1;
    }
    names
}

/// The modules of a crate's files, each with what it names.
struct Crate {
    modules: BTreeMap<Vec<String>, Names>,
    /// Each module's code, to find where a glob re-export's item is defined.
    code: BTreeMap<Vec<String>, String>,
}

/// A file's module: `sim/env.rs` is `sim::env`, `learn/dqn/agent/mod.rs` is `learn::dqn::agent`,
/// `lib.rs` the crate root.
fn module_of(rel: &str) -> Vec<String> {
    let rel = rel.strip_suffix(".rs").unwrap();
    let mut segments: Vec<String> = rel.split('/').map(str::to_string).collect();
    if matches!(
        segments.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        segments.pop();
    }
    segments
}

impl Crate {
    /// The crate of `files`, each `(path under src/, text)`.
    fn of(files: &[(String, String)]) -> Crate {
        let paths: BTreeSet<Vec<String>> = files.iter().map(|(rel, _)| module_of(rel)).collect();
        let mut modules = BTreeMap::new();
        let mut code = BTreeMap::new();
        for (rel, text) in files {
            let m = module_of(rel);
            if rel.ends_with("main.rs") {
                continue;
            }
            let children = paths
                .iter()
                .filter(|p| p.len() == m.len() + 1 && p.starts_with(&m))
                .map(|p| p.last().unwrap().clone())
                .collect();
            let c = code_of(text);
            modules.insert(m.clone(), names_in(&c, &children));
            code.insert(m, c);
        }
        Crate { modules, code }
    }

    /// The module that holds what `path`, written in module `from`, names: its longest prefix
    /// that is a module, followed through that module's re-exports of the next name.
    fn resolve(&self, from: &[String], path: &[String], depth: usize) -> Vec<String> {
        let mut at: Vec<String> = from.to_vec();
        let mut rest = path;
        match path.first().map(String::as_str) {
            Some("crate") => {
                at.clear();
                rest = &path[1..];
            }
            Some("self") => rest = &path[1..],
            _ => {}
        }
        while rest.first().map(String::as_str) == Some("super") {
            at.pop();
            rest = &rest[1..];
        }
        for name in rest {
            if name == "self" || name == "*" {
                break;
            }
            let mut child = at.clone();
            child.push(name.clone());
            if self.modules.contains_key(&child) {
                at = child;
                continue;
            }
            if depth < 8 {
                if let Some(target) = self.reexported(&at, name, depth) {
                    return target;
                }
            }
            break;
        }
        at
    }

    /// Where module `m` re-exports `name` from, if it does: by name, or from a glob whose
    /// module defines or re-exports it.
    fn reexported(&self, m: &[String], name: &str, depth: usize) -> Option<Vec<String>> {
        let names = self.modules.get(m)?;
        for r in &names.reexports {
            let known_as = r.alias.as_deref().or(r.segments.last().map(String::as_str));
            if known_as == Some(name) {
                return Some(self.resolve(m, &r.segments, depth + 1));
            }
        }
        for r in &names.reexports {
            if r.segments.last().map(String::as_str) == Some("*") {
                let from = self.resolve(m, &r.segments[..r.segments.len() - 1], depth + 1);
                let defines = self.code.get(&from).is_some_and(|code| {
                    let t = tokens(code);
                    t.windows(2).any(|w| {
                        matches!(&w[0], Token::Word(k) if matches!(k.as_str(),
                            "fn" | "struct" | "enum" | "trait" | "type" | "const" | "static" | "mod"))
                            && w[1] == Token::Word(name.to_string())
                    })
                });
                if defines {
                    return Some(from);
                }
                if let Some(target) = self.reexported(&from, name, depth + 1) {
                    return Some(target);
                }
            }
        }
        None
    }

    /// An edge a -> b for every path in a's code that names something b holds, where neither
    /// module contains the other (a module declares and re-exports its own submodules, which
    /// read its items: one unit).
    fn edges(&self) -> BTreeMap<String, BTreeSet<String>> {
        let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (m, names) in &self.modules {
            for p in &names.paths {
                let target = self.resolve(m, &p.segments, 0);
                if target.starts_with(m) || m.starts_with(&target) {
                    continue;
                }
                edges
                    .entry(m.join("::"))
                    .or_default()
                    .insert(target.join("::"));
            }
        }
        edges
    }
}

/// The pairs of modules that import each other, each once, in order.
fn mutual_pairs(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<(String, String)> {
    let mut pairs = Vec::new();
    for (a, bs) in edges {
        for b in bs {
            if a < b && edges.get(b).is_some_and(|back| back.contains(a)) {
                pairs.push((a.clone(), b.clone()));
            }
        }
    }
    pairs
}

fn crate_files(src: &Path) -> Vec<(String, String)> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files
        .iter()
        .map(|f| {
            let rel = f
                .strip_prefix(src)
                .unwrap()
                .to_str()
                .unwrap()
                .replace('\\', "/");
            (rel, fs::read_to_string(f).unwrap())
        })
        .collect()
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn the_top_level_modules_have_no_cycle() {
    let edges = graph(&src());
    assert!(
        edges.contains_key("experiment"),
        "the graph is read: {edges:?}"
    );
    let found = cycles(&edges);
    assert!(found.is_empty(), "module cycles: {found:?}");
}

#[test]
fn every_dependency_points_up_the_stated_layers() {
    let edges = graph(&src());
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut wrong = Vec::new();
    for (a, bs) in &edges {
        let ra = rank(a).unwrap_or_else(|| panic!("module `{a}` is in no layer of LAYERS"));
        for b in bs {
            let rb = rank(b).unwrap_or_else(|| panic!("module `{b}` is in no layer of LAYERS"));
            if rb >= ra {
                wrong.push(format!("{a} -> {b}"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "dependencies against the layer order: {wrong:?}"
    );
}

#[test]
fn the_cycle_finder_finds_a_cycle() {
    let mut edges = BTreeMap::new();
    let set = |xs: &[&str]| xs.iter().map(|x| x.to_string()).collect::<BTreeSet<_>>();
    edges.insert("a".to_string(), set(&["b"]));
    edges.insert("b".to_string(), set(&["c"]));
    edges.insert("c".to_string(), set(&["a"]));
    edges.insert("d".to_string(), set(&["a"]));
    assert_eq!(cycles(&edges), vec![vec!["a", "b", "c"]]);
    let code = code_of("use crate::{sim, agents::X};\n// crate::cli\n#[cfg(test)]\nmod tests { use crate::dashboard; }\n");
    assert_eq!(referenced(&code), set(&["agents", "sim"]));
}

#[test]
fn no_two_files_import_each_other() {
    let edges = Crate::of(&crate_files(&src())).edges();
    assert!(
        edges
            .get("sim::env")
            .is_some_and(|to| to.contains("sim::rules")),
        "the file graph is read: {edges:?}"
    );
    let pairs = mutual_pairs(&edges);
    assert!(pairs.is_empty(), "files that import each other: {pairs:?}");
}

#[test]
fn the_pair_finder_finds_files_that_import_each_other() {
    let file = |rel: &str, text: &str| (rel.to_string(), text.to_string());
    let files = [
        file("lib.rs", "pub mod sim;\n"),
        file(
            "sim/mod.rs",
            "mod a;\nmod b;\nmod c;\nmod d;\nmod e;\npub use c::Shared;\n",
        ),
        // a and b, directly and through a `use` group.
        file(
            "sim/a.rs",
            "use super::b::Thing;\nuse super::e;\npub struct Other;\n",
        ),
        file(
            "sim/b.rs",
            "use crate::sim::{a::Other, c};\npub struct Thing;\n",
        ),
        // c and d, d through its parent's re-export of c's item.
        file(
            "sim/c.rs",
            "use super::*;\npub struct Shared;\nfn f() { super::d::g() }\n",
        ),
        file("sim/d.rs", "use super::Shared;\npub fn g() {}\n"),
        // e names a only in a comment and in its tests; a module and its parent are one unit.
        file(
            "sim/e.rs",
            "// super::a\n#[cfg(test)]\nmod tests { use super::super::a::Other; }\n",
        ),
    ];
    let edges = Crate::of(&files).edges();
    assert_eq!(
        mutual_pairs(&edges),
        vec![
            ("sim::a".to_string(), "sim::b".to_string()),
            ("sim::c".to_string(), "sim::d".to_string()),
        ],
        "{edges:?}"
    );
    assert!(!edges.contains_key("sim::e"), "{edges:?}");
}
