//! The layers of DESIGN.md import one way, and so do the files inside them: reads `src/`,
//! builds the graph of the crate's top-level modules (`skeleton`, `formats`, `sink`, ...)
//! from the `crate::…` paths of each file (and the `super::…` paths that climb out of a
//! top-level module), and the graph of its files from every `crate::`, `super::`, `self::`
//! and child-module path (a path lands in the file of its longest module prefix, through
//! `pub use` re-exports, which are no edges of their own), with the `#[cfg(test)]` modules
//! aside; fails on a cycle in either, naming the files whose imports close it. Comments
//! and doc links do not count: only code.

mod source_support;

use std::collections::{BTreeMap, BTreeSet};

use source_support::{SourceFile, library_files};

/// One import of another top-level module: `from` uses `to` at `path:line`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Edge {
    from: String,
    to: String,
    at: String,
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The identifier starting at `i` (after spaces), and the index past it.
fn ident_at(chars: &[char], mut i: usize) -> (String, usize) {
    while i < chars.len() && chars[i].is_whitespace() {
        i += 1;
    }
    let start = i;
    while i < chars.len() && is_ident(chars[i]) {
        i += 1;
    }
    (chars[start..i].iter().collect(), i)
}

/// Skips spaces and a `::` at `i`; the index past them, or `None` without a `::`.
fn path_sep(chars: &[char], mut i: usize) -> Option<usize> {
    while i < chars.len() && chars[i].is_whitespace() {
        i += 1;
    }
    (chars.get(i) == Some(&':') && chars.get(i + 1) == Some(&':')).then_some(i + 2)
}

/// The first segments a path reaches from `i` (just after `crate::`): one name, or each
/// item's first name in a `{a::b, c}` group.
fn first_segments(chars: &[char], mut i: usize) -> Vec<String> {
    while i < chars.len() && chars[i].is_whitespace() {
        i += 1;
    }
    if chars.get(i) != Some(&'{') {
        let (name, _) = ident_at(chars, i);
        return vec![name];
    }
    let close = source_support::matching_brace(chars, i);
    let mut names = Vec::new();
    let mut depth = 0;
    let mut item_start = true;
    for j in i + 1..close {
        match chars[j] {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => item_start = true,
            c if item_start && is_ident(c) => {
                names.push(ident_at(chars, j).0);
                item_start = false;
            }
            _ => {}
        }
    }
    names
}

/// Every import of `file` that reaches another top-level module.
fn edges_of(file: &SourceFile) -> Vec<Edge> {
    let Some(from) = file.module.first() else {
        return Vec::new();
    };
    let chars: Vec<char> = file.code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let starts_word = i == 0 || !(is_ident(chars[i - 1]) || chars[i - 1] == '$');
        if !starts_word || !is_ident(chars[i]) {
            i += 1;
            continue;
        }
        let (word, end) = ident_at(&chars, i);
        let targets = match word.as_str() {
            "crate" => path_sep(&chars, end).map(|j| first_segments(&chars, j)),
            "super" => super_targets(&chars, i, &file.module),
            _ => None,
        };
        for to in targets.into_iter().flatten() {
            if to != *from && !to.is_empty() && to != "self" && to != "super" {
                out.push(Edge {
                    from: from.clone(),
                    to,
                    at: format!("{}:{}", file.path, source_support::line_of(&chars, i)),
                });
            }
        }
        i = end;
    }
    out
}

/// For a `super::super::…` path at `i` in a file of module path `module`: the top-level
/// modules it names when it climbs to the crate root, else `None` (it stays inside).
fn super_targets(chars: &[char], mut i: usize, module: &[String]) -> Option<Vec<String>> {
    let mut depth = 0;
    loop {
        let (word, end) = ident_at(chars, i);
        if word != "super" {
            break;
        }
        let Some(next) = path_sep(chars, end) else {
            break;
        };
        depth += 1;
        i = next;
    }
    (depth >= module.len() && depth > 0).then(|| first_segments(chars, i))
}

/// Every edge of the crate's graph of top-level modules.
fn crate_edges(files: &[SourceFile]) -> Vec<Edge> {
    let mut edges: Vec<Edge> = files.iter().flat_map(edges_of).collect();
    edges.sort();
    edges
}

/// The strongly connected components with more than one module (each one a cycle or
/// several), each as its sorted module names.
fn cyclic_components(edges: &[Edge]) -> Vec<Vec<String>> {
    let mut graph: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for e in edges {
        graph.entry(&e.from).or_default().insert(&e.to);
        graph.entry(&e.to).or_default();
    }
    let reach = |start: &str| {
        let mut seen = BTreeSet::new();
        let mut stack = vec![start];
        while let Some(n) = stack.pop() {
            for &m in &graph[n] {
                if seen.insert(m) {
                    stack.push(m);
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&str, BTreeSet<&str>> = graph.keys().map(|&n| (n, reach(n))).collect();
    let mut components: BTreeSet<Vec<String>> = BTreeSet::new();
    for (&n, r) in &reaches {
        if !r.contains(n) {
            continue;
        }
        let comp: Vec<String> = r
            .iter()
            .filter(|m| reaches[*m].contains(n))
            .map(|m| m.to_string())
            .collect();
        if comp.len() > 1 {
            components.insert(comp);
        }
    }
    components.into_iter().collect()
}

/// A report of each cycle: its modules, and every import between two of them (the files
/// that close it), one per line.
fn cycle_report(edges: &[Edge]) -> String {
    let mut report = String::new();
    for comp in cyclic_components(edges) {
        report.push_str(&format!("cycle among {}:\n", comp.join(", ")));
        let inside = |m: &String| comp.contains(m);
        let mut pairs: BTreeMap<(&str, &str), Vec<&str>> = BTreeMap::new();
        for e in edges.iter().filter(|e| inside(&e.from) && inside(&e.to)) {
            pairs.entry((&e.from, &e.to)).or_default().push(&e.at);
        }
        for ((from, to), at) in pairs {
            report.push_str(&format!("  {from} -> {to}: {}\n", at.join(", ")));
        }
    }
    report
}

#[test]
fn top_level_modules_import_one_way() {
    let files = library_files();
    let edges = crate_edges(&files);
    // The reader must see the imports at all, or the check would pass on nothing.
    assert!(
        edges
            .iter()
            .any(|e| e.from == "formats" && e.to == "skeleton"),
        "no formats -> skeleton edge found: the source reader is broken"
    );
    let report = cycle_report(&edges);
    assert!(report.is_empty(), "module cycles in src/:\n{report}");
}

/// The checker itself: a cycle made of a `use crate::{…}` group and a `super::super::`
/// path is found and named by file, while comments, strings and test modules are not read.
#[test]
fn a_cycle_is_found_and_named() {
    let file = |path: &str, module: &[&str], text: &str| SourceFile {
        path: path.to_string(),
        module: module.iter().map(|m| m.to_string()).collect(),
        code: source_support::strip_test_items(&source_support::blank_comments_and_literals(text)),
    };
    let files = [
        file(
            "src/a/x.rs",
            &["a", "x"],
            "use crate::{b::Thing, skeleton};\n// crate::c::Nothing\nconst S: &str = \"crate::c\";",
        ),
        file("src/b/mod.rs", &["b"], "fn f() { super::a::g(); }"),
        file(
            "src/c/y.rs",
            &["c", "y"],
            "use super::Z;\n#[cfg(test)]\nmod tests { use crate::a::X; }",
        ),
    ];
    let edges = crate_edges(&files);
    let pairs: Vec<(&str, &str)> = edges
        .iter()
        .map(|e| (e.from.as_str(), e.to.as_str()))
        .collect();
    assert_eq!(pairs, [("a", "b"), ("a", "skeleton"), ("b", "a")]);
    let report = cycle_report(&edges);
    assert!(report.contains("cycle among a, b"), "{report}");
    assert!(report.contains("a -> b: src/a/x.rs:1"), "{report}");
    assert!(report.contains("b -> a: src/b/mod.rs:1"), "{report}");
    assert!(!report.contains("skeleton"), "{report}");
}

/// Every path of a `use` tree or expression starting at `i` (a segment), each as its
/// segments (`a::{b, c::d}` -> `[a, b]`, `[a, c, d]`; a glob or `self` in a group ends
/// its path at the module before it), and the index past the tree.
fn path_tree(chars: &[char], mut i: usize) -> (Vec<Vec<String>>, usize) {
    while i < chars.len() && chars[i].is_whitespace() {
        i += 1;
    }
    if chars.get(i) == Some(&'{') {
        let close = source_support::matching_brace(chars, i);
        let mut out = Vec::new();
        let mut depth = 0;
        let mut item = i + 1;
        for j in i + 1..=close {
            match chars[j] {
                '{' => depth += 1,
                '}' if depth > 0 => depth -= 1,
                ',' | '}' if depth == 0 => {
                    if chars[item..j].iter().any(|c| is_ident(*c)) {
                        out.extend(path_tree(chars, item).0);
                    }
                    item = j + 1;
                }
                _ => {}
            }
        }
        return (out, close + 1);
    }
    let (name, end) = ident_at(chars, i);
    if name.is_empty() || name == "self" {
        return (vec![Vec::new()], end.max(i + 1));
    }
    match path_sep(chars, end) {
        Some(next) => {
            let (paths, after) = path_tree(chars, next);
            let paths = paths
                .into_iter()
                .map(|mut p| {
                    p.insert(0, name.clone());
                    p
                })
                .collect();
            (paths, after)
        }
        None => (vec![vec![name]], end),
    }
}

/// True when the path at `i` is the tree of a `pub use` (any `pub(…)` too): a module's
/// facade, which re-exports and imports nothing itself.
fn is_reexport(chars: &[char], i: usize) -> bool {
    let before: String = chars[..i].iter().rev().take(40).collect::<String>();
    let before: String = before.chars().rev().collect();
    let words: Vec<&str> = before
        .split(|c: char| !is_ident(c))
        .filter(|w| !w.is_empty())
        .collect();
    let n = words.len();
    n >= 2
        && words[n - 1] == "use"
        && (words[n - 2] == "pub"
            || (n >= 3 && words[n - 3] == "pub" && before.trim_end().ends_with("use")))
}

/// A file's paths from the crate root, each with its line and whether it is a `pub use`.
fn crate_paths(
    file: &SourceFile,
    modules: &BTreeSet<Vec<String>>,
) -> Vec<(Vec<String>, usize, bool)> {
    let chars: Vec<char> = file.code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let starts_word = i == 0 || !(is_ident(chars[i - 1]) || matches!(chars[i - 1], '$' | ':'));
        if !starts_word || !is_ident(chars[i]) {
            i += 1;
            continue;
        }
        let (word, end) = ident_at(&chars, i);
        let Some(next) = path_sep(&chars, end) else {
            i = end;
            continue;
        };
        let mut child = file.module.clone();
        child.push(word.clone());
        let (base, from) = match word.as_str() {
            "crate" => (Some(Vec::new()), next),
            "self" => (Some(file.module.clone()), next),
            "super" => {
                let (mut up, mut at) = (1, next);
                while let (w, e) = ident_at(&chars, at)
                    && w == "super"
                    && let Some(n) = path_sep(&chars, e)
                {
                    up += 1;
                    at = n;
                }
                let keep = file.module.len().checked_sub(up);
                (keep.map(|k| file.module[..k].to_vec()), at)
            }
            _ if modules.contains(&child) => (Some(file.module.clone()), i),
            _ => (None, next),
        };
        let Some(base) = base else {
            i = end;
            continue;
        };
        let (tails, after) = path_tree(&chars, from);
        let line = source_support::line_of(&chars, i);
        let facade = is_reexport(&chars, i);
        for tail in tails {
            let mut path = base.clone();
            path.extend(tail);
            out.push((path, line, facade));
        }
        i = after.max(end);
    }
    out
}

/// The file a crate path lands in: the longest prefix of it that is a file's module,
/// followed through that module's re-exports (`pub use`) of the next name.
fn landing(
    modules: &BTreeSet<Vec<String>>,
    reexports: &BTreeMap<Vec<String>, BTreeMap<String, Vec<String>>>,
    path: &[String],
) -> Option<Vec<String>> {
    let mut path = path.to_vec();
    for _ in 0..8 {
        let n = (0..=path.len())
            .rev()
            .find(|&n| modules.contains(&path[..n]))?;
        let module = path[..n].to_vec();
        let target = path
            .get(n)
            .and_then(|name| reexports.get(&module)?.get(name));
        match target {
            Some(t) if !t.starts_with(&path[..=n]) => {
                let mut next = t.clone();
                next.extend_from_slice(&path[n + 1..]);
                path = next;
            }
            _ => return Some(module),
        }
    }
    None
}

/// Every edge of the graph of the crate's files, each file named by its module path
/// joined with `::` (`lib` for the crate root). A `pub use` is no edge of its own: a path
/// through it lands in the file it re-exports from.
fn file_edges(files: &[SourceFile]) -> Vec<Edge> {
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| f.module.clone()).collect();
    let paths: Vec<_> = files.iter().map(|f| crate_paths(f, &modules)).collect();
    let mut reexports: BTreeMap<Vec<String>, BTreeMap<String, Vec<String>>> = BTreeMap::new();
    for (f, ps) in files.iter().zip(&paths) {
        for (p, _, facade) in ps {
            if let (true, Some(last)) = (*facade, p.last()) {
                reexports
                    .entry(f.module.clone())
                    .or_default()
                    .insert(last.clone(), p.clone());
            }
        }
    }
    let name = |m: &[String]| {
        if m.is_empty() {
            "lib".to_string()
        } else {
            m.join("::")
        }
    };
    let mut edges = Vec::new();
    for (f, ps) in files.iter().zip(&paths) {
        for (p, line, facade) in ps {
            if *facade {
                continue;
            }
            if let Some(to) = landing(&modules, &reexports, p)
                && to != f.module
            {
                edges.push(Edge {
                    from: name(&f.module),
                    to: name(&to),
                    at: format!("{}:{line}", f.path),
                });
            }
        }
    }
    edges.sort();
    edges.dedup();
    edges
}

/// Top-level modules whose files still import in a circle, owned by another change in
/// flight (issue 25: `monitor/` and `sink/` are being reworked beside this one). Their
/// circles are printed, not failed; an entry whose circles are gone fails, so that it is
/// taken off.
const FILE_CYCLES_PENDING: &[&str] = &["monitor", "sink"];

#[test]
fn files_import_one_way() {
    let files = library_files();
    let edges = file_edges(&files);
    assert!(
        edges
            .iter()
            .any(|e| e.from == "style::positional::transfer" && e.to == "style::analysis::spectrum"),
        "no style::positional::transfer -> style::analysis::spectrum edge: the reader is broken"
    );
    let top = |m: &str| m.split("::").next().unwrap_or(m).to_string();
    let pending = |comp: &[String]| {
        comp.iter()
            .all(|m| FILE_CYCLES_PENDING.contains(&top(m).as_str()))
    };
    let (waiting, failing): (Vec<Edge>, Vec<Edge>) = {
        let comps = cyclic_components(&edges);
        let in_pending = |e: &Edge| {
            comps
                .iter()
                .any(|c| pending(c) && c.contains(&e.from) && c.contains(&e.to))
        };
        edges.iter().cloned().partition(in_pending)
    };
    let report = cycle_report(&failing);
    assert!(report.is_empty(), "file cycles in src/:\n{report}");
    let waiting_report = cycle_report(&waiting);
    if !waiting_report.is_empty() {
        eprintln!("file cycles still pending ({FILE_CYCLES_PENDING:?}):\n{waiting_report}");
    }
    for m in FILE_CYCLES_PENDING {
        assert!(
            waiting_report.contains(&format!("cycle among {m}")),
            "{m}'s files import one way now: take it off FILE_CYCLES_PENDING"
        );
    }
}

/// The file checker itself: two files of one folder that use each other's items are a
/// cycle, named by file; a `pub use` facade is no edge, and a path through it lands in
/// the file it re-exports from.
#[test]
fn a_file_cycle_is_found_through_a_facade() {
    let file = |path: &str, module: &[&str], text: &str| SourceFile {
        path: path.to_string(),
        module: module.iter().map(|m| m.to_string()).collect(),
        code: source_support::strip_test_items(&source_support::blank_comments_and_literals(text)),
    };
    let files = [
        file(
            "src/a/mod.rs",
            &["a"],
            "pub mod x;\npub mod y;\npub use x::Thing;\npub struct Base;",
        ),
        file(
            "src/a/x.rs",
            &["a", "x"],
            "use super::{Base, y::Other};\npub struct Thing;",
        ),
        file(
            "src/a/y.rs",
            &["a", "y"],
            "pub struct Other;\nfn f() { crate::a::Thing; }",
        ),
    ];
    let edges = file_edges(&files);
    let pairs: Vec<(&str, &str)> = edges
        .iter()
        .map(|e| (e.from.as_str(), e.to.as_str()))
        .collect();
    assert_eq!(pairs, [("a::x", "a"), ("a::x", "a::y"), ("a::y", "a::x")]);
    let report = cycle_report(&edges);
    assert!(report.contains("cycle among a::x, a::y"), "{report}");
    assert!(report.contains("a::y -> a::x: src/a/y.rs:2"), "{report}");
    assert!(!report.contains("cycle among a,"), "{report}");
}
