//! No function of `src/` over [`MAX_LINES`] lines (the `#[cfg(test)]` modules aside): a
//! long function hides its steps; name them. Counts the lines from the `fn` keyword to the
//! closing brace, both included (doc comments and attributes not counted; closures and
//! nested functions count in the function that holds them). And no file of `src/` whose
//! code before its tests runs past [`MAX_FILE_LINES`] lines: a file that long holds more
//! than one thing; split it.

mod source_support;

use source_support::{SourceFile, library_files, line_of, matching_brace};

/// The longest a function of `src/` may be, lines.
const MAX_LINES: usize = 150;

/// The most lines a file of `src/` may have before its first `#[cfg(test)]` item (all of
/// it without one).
const MAX_FILE_LINES: usize = 800;

/// Files over [`MAX_FILE_LINES`] that another change in flight is splitting (issue 25:
/// `pipeline.rs` and `post/retarget.rs`); printed, not failed, and failed once they fit,
/// so that they are taken off.
const FILES_PENDING: &[&str] = &[];

/// One function: its name, where it starts, how many lines it spans.
#[derive(Debug, PartialEq)]
struct Function {
    name: String,
    at: String,
    lines: usize,
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Every function with a body in `file` (trait methods without one are skipped).
fn functions_of(file: &SourceFile) -> Vec<Function> {
    let chars: Vec<char> = file.code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i + 2 < chars.len() {
        let is_fn = chars[i] == 'f'
            && chars[i + 1] == 'n'
            && chars[i + 2].is_whitespace()
            && (i == 0 || !is_ident(chars[i - 1]));
        if !is_fn {
            i += 1;
            continue;
        }
        let mut j = i + 2;
        while j < chars.len() && chars[j].is_whitespace() {
            j += 1;
        }
        let name_start = j;
        while j < chars.len() && is_ident(chars[j]) {
            j += 1;
        }
        let name: String = chars[name_start..j].iter().collect();
        // The body opens at the first `{` outside the signature's parentheses, generics
        // and brackets; a `;` first means a declaration without a body.
        let mut depth = 0i32;
        while j < chars.len() {
            match chars[j] {
                '(' | '[' | '<' => depth += 1,
                ')' | ']' => depth -= 1,
                '>' if chars[j - 1] != '-' && chars[j - 1] != '=' => depth -= 1,
                '{' | ';' if depth <= 0 => break,
                _ => {}
            }
            j += 1;
        }
        if !name.is_empty() && chars.get(j) == Some(&'{') {
            let close = matching_brace(&chars, j);
            let first = line_of(&chars, i);
            out.push(Function {
                name,
                at: format!("{}:{first}", file.path),
                lines: line_of(&chars, close) - first + 1,
            });
        }
        i += 2;
    }
    out
}

#[test]
fn no_function_of_src_is_over_the_limit() {
    let functions: Vec<Function> = library_files().iter().flat_map(functions_of).collect();
    // The reader must see the functions at all, or the check would pass on nothing.
    assert!(
        functions.len() > 500,
        "only {} functions found",
        functions.len()
    );
    let mut long: Vec<&Function> = functions.iter().filter(|f| f.lines > MAX_LINES).collect();
    long.sort_by_key(|f| std::cmp::Reverse(f.lines));
    let report: Vec<String> = long
        .iter()
        .map(|f| format!("  {} ({}): {} lines", f.name, f.at, f.lines))
        .collect();
    assert!(
        long.is_empty(),
        "functions over {MAX_LINES} lines in src/ (name their steps):\n{}",
        report.join("\n")
    );
}

/// The counter itself: a body's lines, signatures with generics, closures returning
/// `impl Fn`, and declarations without a body; strings and test modules are not read.
#[test]
fn function_lengths_are_counted() {
    let text = "fn short() {}\n\
        pub fn generic<T: Into<f64>>(x: T) -> Vec<[u8; 2]> where T: Copy {\n\
            let s = \"fn fake() {\";\n\
            vec![]\n\
        }\n\
        trait A { fn declared(&self) -> u8; }\n\
        fn maker() -> impl Fn(u8) -> u8 {\n\
            |x| x\n\
        }\n\
        #[cfg(test)]\n\
        mod tests { fn hidden() {} }\n";
    let file = SourceFile {
        path: "src/x.rs".into(),
        module: vec!["x".into()],
        code: source_support::strip_test_items(&source_support::blank_comments_and_literals(text)),
    };
    let found: Vec<(String, usize)> = functions_of(&file)
        .into_iter()
        .map(|f| (f.name, f.lines))
        .collect();
    let expected = [("short", 1), ("generic", 4), ("maker", 3)];
    let expected: Vec<(String, usize)> =
        expected.iter().map(|&(n, l)| (n.to_string(), l)).collect();
    assert_eq!(found, expected);
}

/// The lines of `text` before its first line that starts a `#[cfg(test)]` item.
fn code_lines(text: &str) -> usize {
    text.lines()
        .position(|l| l.starts_with("#[cfg(test)]"))
        .unwrap_or_else(|| text.lines().count())
}

#[test]
fn no_file_of_src_is_over_the_limit() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut over = Vec::new();
    for f in library_files() {
        let text = std::fs::read_to_string(root.join(&f.path)).unwrap();
        let n = code_lines(&text);
        let pending = FILES_PENDING.contains(&f.path.as_str());
        if n > MAX_FILE_LINES && !pending {
            over.push(format!("{}: {n} lines before its tests", f.path));
        } else if pending {
            assert!(
                n > MAX_FILE_LINES,
                "{} fits now ({n} lines): take it off FILES_PENDING",
                f.path
            );
            eprintln!("{}: {n} lines before its tests (pending)", f.path);
        }
    }
    assert!(
        over.is_empty(),
        "files over {MAX_FILE_LINES} lines of code:\n{}",
        over.join("\n")
    );
}

#[test]
fn code_lines_stop_at_the_tests() {
    assert_eq!(code_lines("a\nb\n#[cfg(test)]\nmod tests {}\n"), 2);
    assert_eq!(code_lines("a\nb\n"), 2);
    assert_eq!(code_lines("a\n    #[cfg(test)]\nb\n"), 3);
}
