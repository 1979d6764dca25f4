//! Shared by the tests that check the shape of `src/` (`module_graph`, `function_length`):
//! the crate's source files, each with its module path and its code with comments, string
//! and char literals blanked and `#[cfg(test)]` items removed. Blanking keeps every
//! newline, so line numbers still match the file. A small hand lexer, not a Rust parser:
//! enough for this repository's code, which `cargo fmt` keeps regular.
#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};

/// One file of `src/`, read and blanked.
pub struct SourceFile {
    /// The path relative to the repository root, e.g. `src/sink/udp.rs`.
    pub path: String,
    /// The module path of the file inside the crate, e.g. `["sink", "udp"]`; empty for
    /// `lib.rs`.
    pub module: Vec<String>,
    /// The code: comments and literals blanked to spaces, `#[cfg(test)]` items removed
    /// (also blanked), newlines kept.
    pub code: String,
}

/// Every `.rs` file of the library crate under `src/` (not `main.rs`, the binary, which
/// sees the library from outside), sorted by path.
pub fn library_files() -> Vec<SourceFile> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let mut paths = Vec::new();
    collect(&src, &mut paths);
    paths.sort();
    paths
        .into_iter()
        .filter(|p| p != &src.join("main.rs"))
        .map(|p| {
            let text = fs::read_to_string(&p).unwrap();
            let rel = p
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            SourceFile {
                module: module_path(p.strip_prefix(&src).unwrap()),
                code: strip_test_items(&blank_comments_and_literals(&text)),
                path: rel,
            }
        })
        .collect()
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            collect(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `sink/udp.rs` -> `[sink, udp]`, `sink/mod.rs` -> `[sink]`, `lib.rs` -> `[]`.
fn module_path(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// Blanks `//` and `/* */` comments (doc comments too: an intra-doc link is not a
/// dependency), string, byte-string, raw-string and char literals to spaces, keeping
/// newlines and the quotes themselves.
pub fn blank_comments_and_literals(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            loop {
                if i >= b.len() {
                    break;
                }
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if c == 'r' && (next == Some('#') || next == Some('"')) && !ident_before(&b, i) {
            // Raw string r"..." or r#"..."#, or a raw identifier r#name.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            out.push('"');
            for _ in i..j {
                out.push(' ');
            }
            i = j + 1;
            while i < b.len() {
                if b[i] == '"' && (0..hashes).all(|k| b.get(i + 1 + k) == Some(&'#')) {
                    out.push('"');
                    for _ in 0..hashes {
                        out.push(' ');
                    }
                    i += 1 + hashes;
                    break;
                }
                out.push(blank(b[i]));
                i += 1;
            }
        } else if c == '"' {
            out.push('"');
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < b.len() {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
            out.push('"');
            i += 1;
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{..}') or a lifetime ('a, 'static).
            let end = if next == Some('\\') {
                (i + 3..b.len().min(i + 12)).find(|&j| b[j] == '\'')
            } else if b.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(end) => {
                    out.push('\'');
                    for _ in i + 1..end {
                        out.push(' ');
                    }
                    out.push('\'');
                    i = end + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// Whether an identifier character comes right before `i` (so an `r` there is part of a
/// name, not a raw-string prefix); a lone `b` (byte raw string `br"..."`) does not count.
fn ident_before(b: &[char], i: usize) -> bool {
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    i > 0 && is_ident(b[i - 1]) && !(b[i - 1] == 'b' && (i < 2 || !is_ident(b[i - 2])))
}

/// Blanks every item under `#[cfg(test)]` (in this crate: the `mod tests { ... }` blocks),
/// from the attribute to the item's closing brace or semicolon. Expects blanked code.
pub fn strip_test_items(code: &str) -> String {
    const ATTR: &str = "#[cfg(test)]";
    let mut out: Vec<char> = code.chars().collect();
    let chars = out.clone();
    let text: String = chars.iter().collect();
    let mut search = 0;
    while let Some(found) = text[search..].find(ATTR) {
        let start_byte = search + found;
        let start = text[..start_byte].chars().count();
        let mut i = start + ATTR.chars().count();
        // Up to the item's first `{` or `;` at depth zero, then to its matching `}`.
        while i < chars.len() && chars[i] != '{' && chars[i] != ';' {
            i += 1;
        }
        if i < chars.len() && chars[i] == '{' {
            i = matching_brace(&chars, i);
        }
        for c in out.iter_mut().take((i + 1).min(chars.len())).skip(start) {
            if *c != '\n' {
                *c = ' ';
            }
        }
        search = start_byte + ATTR.len();
    }
    out.into_iter().collect()
}

/// The index of the `}` that closes the `{` at `open` (in blanked code).
pub fn matching_brace(chars: &[char], open: usize) -> usize {
    let mut depth = 0usize;
    for (j, &c) in chars.iter().enumerate().skip(open) {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return j;
                }
            }
            _ => {}
        }
    }
    chars.len() - 1
}

/// 1-based line number of char index `i`.
pub fn line_of(chars: &[char], i: usize) -> usize {
    1 + chars[..i].iter().filter(|&&c| c == '\n').count()
}
