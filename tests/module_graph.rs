//! The layers of DESIGN.md import one way: reads `src/`, builds the graph of the crate's
//! top-level modules (`skeleton`, `formats`, `sink`, ...) from the `crate::…` paths of
//! each file (and the `super::…` paths that climb out of a top-level module), with the
//! `#[cfg(test)]` modules aside, and fails on a cycle, naming the files whose imports
//! close it. Comments and doc links do not count: only code.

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
