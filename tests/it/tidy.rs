//! Tidy checks over the source text (STYLE.md point 16, as rust-analyzer's tidy tests):
//! the library's rooms form a stack (each imports only the rooms below it), no two files
//! import each other round a cycle, and no function runs past 120 lines unless a comment
//! above it says why it is one unit. The graph is read from `crate::`, `super::` and
//! `self::` paths; a child module using its parent's items is not an import.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The library's rooms, bottom first: a room may import only the rooms before it.
/// docs/ARCHITECTURE.md draws this stack; a new room goes here and there.
const ROOMS: [&str; 11] =
    ["signals", "model", "integrate", "observe", "job", "store", "spec", "sweep", "plot", "report", "verify"];

/// The longest a function may be without a comment saying why it is one unit.
const MAX_FN_LINES: usize = 120;
/// What that comment says.
const ONE_UNIT: &str = "one unit";

type Module = Vec<String>;

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every library file (not `main.rs` or the binary's `cli/`), by module path.
fn library_files() -> BTreeMap<Module, PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let root = src();
    let mut files = Vec::new();
    walk(&root, &mut files);
    let mut out = BTreeMap::new();
    for p in files {
        let rel = p.strip_prefix(&root).unwrap().with_extension("");
        let mut parts: Module = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
        if parts[0] == "main" || parts[0] == "cli" {
            continue;
        }
        if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
            parts.pop();
        }
        out.insert(parts, p);
    }
    out
}

/// The text without line comments (doc comments name paths that are not imports).
fn code(text: &str) -> String {
    text.lines().map(|l| l.find("//").map_or(l, |i| &l[..i])).collect::<Vec<_>>().join("\n")
}

/// The paths of a use tree starting at `s[i..]`: `a::b::{c, d::{e, f}}` → [a b c], [a b d e], …
fn use_tree(s: &[u8], mut i: usize) -> (Vec<Module>, usize) {
    let mut cur: Module = Vec::new();
    loop {
        while i < s.len() && s[i].is_ascii_whitespace() {
            i += 1;
        }
        if i < s.len() && s[i] == b'{' {
            i += 1;
            let mut out = Vec::new();
            loop {
                let (sub, j) = use_tree(s, i);
                out.extend(sub.into_iter().map(|p| [cur.clone(), p].concat()));
                i = j;
                while i < s.len() && s[i].is_ascii_whitespace() {
                    i += 1;
                }
                match s.get(i) {
                    Some(b',') => i += 1,
                    Some(b'}') => return (out, i + 1),
                    _ => return (out, i),
                }
                while i < s.len() && s[i].is_ascii_whitespace() {
                    i += 1;
                }
                if s.get(i) == Some(&b'}') {
                    return (out, i + 1);
                }
            }
        }
        let start = i;
        while i < s.len() && (s[i].is_ascii_alphanumeric() || s[i] == b'_') {
            i += 1;
        }
        if i == start {
            return (vec![cur], i);
        }
        cur.push(String::from_utf8_lossy(&s[start..i]).into_owned());
        if s[i..].starts_with(b"::") {
            i += 2;
        } else {
            return (vec![cur], i);
        }
    }
}

/// Which library modules each library module imports.
fn imports() -> BTreeMap<Module, BTreeSet<Module>> {
    let files = library_files();
    let resolve = |p: &[String]| (1..=p.len()).rev().map(|k| p[..k].to_vec()).find(|m| files.contains_key(m));
    let mut edges = BTreeMap::new();
    for (module, path) in &files {
        let text = code(&std::fs::read_to_string(path).unwrap());
        let s = text.as_bytes();
        let mut to = BTreeSet::new();
        for kw in ["crate::", "super::", "self::"] {
            let mut from = 0;
            while let Some(k) = text[from..].find(kw) {
                let at = from + k;
                from = at + kw.len();
                if at > 0 && (s[at - 1].is_ascii_alphanumeric() || s[at - 1] == b'_') {
                    continue;
                }
                let mut base: Module = match kw {
                    "crate::" => Vec::new(),
                    // `super` of a file `a/b.rs` is `a`; of `a/b/mod.rs` also `a`
                    "super::" => module[..module.len().saturating_sub(1)].to_vec(),
                    _ => module.clone(),
                };
                for mut p in use_tree(s, from).0 {
                    while p.first().is_some_and(|x| x == "super") {
                        base.pop();
                        p.remove(0);
                    }
                    if let Some(r) = resolve(&[base.clone(), p].concat()) {
                        // itself, or an ancestor (a child using its parent's items)
                        if !module.starts_with(&r) {
                            to.insert(r);
                        }
                    }
                }
            }
        }
        edges.insert(module.clone(), to);
    }
    edges
}

/// The cycles of a graph (strongly connected components of more than one node).
fn cycles<T: Ord + Clone>(edges: &BTreeMap<T, BTreeSet<T>>) -> Vec<Vec<T>> {
    // Tarjan's algorithm; recursion is fine for a graph of about a hundred modules
    struct St<'a, T: Ord> {
        edges: &'a BTreeMap<T, BTreeSet<T>>,
        index: BTreeMap<T, usize>,
        low: BTreeMap<T, usize>,
        stack: Vec<T>,
        on: BTreeSet<T>,
        out: Vec<Vec<T>>,
    }
    fn go<T: Ord + Clone>(st: &mut St<T>, v: &T) {
        let n = st.index.len();
        st.index.insert(v.clone(), n);
        st.low.insert(v.clone(), n);
        st.stack.push(v.clone());
        st.on.insert(v.clone());
        for w in st.edges.get(v).into_iter().flatten() {
            if !st.index.contains_key(w) {
                go(st, w);
                let lw = st.low[w];
                let lv = st.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if st.on.contains(w) {
                let iw = st.index[w];
                let lv = st.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if st.low[v] == st.index[v] {
            let mut c = Vec::new();
            loop {
                let w = st.stack.pop().unwrap();
                st.on.remove(&w);
                let done = &w == v;
                c.push(w);
                if done {
                    break;
                }
            }
            if c.len() > 1 {
                st.out.push(c);
            }
        }
    }
    let mut st =
        St { edges, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on: BTreeSet::new(), out: Vec::new() };
    for v in edges.keys() {
        if !st.index.contains_key(v) {
            go(&mut st, v);
        }
    }
    st.out
}

#[test]
fn the_use_tree_reader_finds_every_path_of_a_group() {
    let (p, _) = use_tree(b"a::b::{c, d::{e, f}, g}; x", 0);
    let got: Vec<String> = p.iter().map(|m| m.join("::")).collect();
    assert_eq!(got, ["a::b::c", "a::b::d::e", "a::b::d::f", "a::b::g"]);
    // and the graph reader sees the imports it must: sweep's executor uses the job room
    let g = imports();
    assert!(g[&vec!["sweep".to_string(), "execute".to_string()]].contains(&vec!["job".to_string()]));
    assert!(cycles(&BTreeMap::from([(1, BTreeSet::from([2])), (2, BTreeSet::from([1])), (3, BTreeSet::new())])).len() == 1);
}

#[test]
fn no_two_library_files_import_each_other_round_a_cycle() {
    let found = cycles(&imports());
    let shown: Vec<String> = found.iter().map(|c| c.iter().map(|m| m.join("/")).collect::<Vec<_>>().join(" ↔ ")).collect();
    assert!(shown.is_empty(), "import cycles among files: {shown:#?}");
}

#[test]
fn each_room_imports_only_the_rooms_below_it() {
    let files = library_files();
    let rooms: BTreeSet<&str> = files.keys().filter_map(|m| m.first().map(String::as_str)).collect();
    let unknown: Vec<&&str> = rooms.iter().filter(|r| !ROOMS.contains(r)).collect();
    assert!(unknown.is_empty(), "rooms not in the stack of tests/it/tidy.rs (and docs/ARCHITECTURE.md): {unknown:?}");
    let rank = |r: &str| ROOMS.iter().position(|x| *x == r).unwrap();
    let mut upward = Vec::new();
    for (from, to) in imports() {
        let Some(a) = from.first() else { continue };
        for t in to {
            let Some(b) = t.first() else { continue };
            if a != b && rank(b) > rank(a) {
                upward.push(format!("{} imports {} ({a} is below {b})", from.join("/"), t.join("/")));
            }
        }
    }
    assert!(upward.is_empty(), "imports up the stack {ROOMS:?}: {upward:#?}");
}

#[test]
fn the_architecture_page_draws_the_stack_the_test_keeps() {
    let arch = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/ARCHITECTURE.md")).unwrap();
    let drawn = ROOMS.join(" → ");
    assert!(arch.contains(&drawn), "docs/ARCHITECTURE.md must draw the stack as `{drawn}`");
}

#[test]
fn no_function_runs_past_120_lines_without_saying_why() {
    let mut long = Vec::new();
    let mut all = library_files().into_values().collect::<Vec<_>>();
    all.extend(std::fs::read_dir(src().join("cli")).unwrap().map(|e| e.unwrap().path()));
    all.push(src().join("main.rs"));
    for path in all {
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let indent = &l[..l.len() - t.len()];
            let t = t
                .strip_prefix("pub ")
                .or_else(|| t.strip_prefix("pub(crate) "))
                .or_else(|| t.strip_prefix("pub(super) "))
                .unwrap_or(t);
            let t = t.strip_prefix("const ").unwrap_or(t);
            let Some(name) = t.strip_prefix("fn ") else { continue };
            let close = format!("{indent}}}");
            let Some(len) = lines[i..].iter().position(|x| x.starts_with(&close) && x.len() == close.len()) else { continue };
            if len < MAX_FN_LINES {
                continue;
            }
            let above = lines[..i].iter().rev().take_while(|x| {
                let x = x.trim_start();
                x.starts_with("//") || x.starts_with("#[")
            });
            if !above.into_iter().any(|x| x.to_lowercase().contains(ONE_UNIT)) {
                let name: String = name.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                long.push(format!("{}:{} fn {name}: {} lines", path.strip_prefix(src()).unwrap().display(), i + 1, len + 1));
            }
        }
    }
    assert!(long.is_empty(), "functions over {MAX_FN_LINES} lines with no `{ONE_UNIT}` comment above them: {long:#?}");
}

#[test]
fn the_guide_lists_every_section_it_has() {
    let guide = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/GUIDE.md")).unwrap();
    // GitHub's anchor of a heading: lower case, spaces to '-', punctuation but '-' and '_' dropped
    let anchor = |h: &str| -> String {
        h.trim()
            .to_lowercase()
            .chars()
            .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
            .map(|c| if c == ' ' { '-' } else { c })
            .collect()
    };
    let sections: Vec<String> = guide.lines().filter_map(|l| l.strip_prefix("## ")).map(anchor).collect();
    let listed: Vec<String> = guide
        .lines()
        .filter(|l| l.starts_with("- ["))
        .filter_map(|l| l.split("](#").nth(1))
        .map(|r| r.trim_end_matches(')').to_string())
        .collect();
    assert_eq!(listed, sections, "docs/GUIDE.md's contents must list its ## sections, in order");
}

#[test]
fn reliability_lists_the_top_level_keys_the_parser_allows() {
    let dir = crate::common::tmp("tidy_keys");
    let spec = dir.join("bad.toml");
    std::fs::write(&spec, "name = \"k\"\nsystem = \"II\"\ngrdi = 1\n").unwrap();
    let (code, _, err) = crate::common::run(&["plan", spec.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    let allowed = |t: &str| {
        t.split("allowed: ").nth(1).map(|s| s.split([' ', '`']).filter(|w| !w.is_empty()).collect::<Vec<_>>().join(" "))
    };
    let from_code = allowed(err.lines().find(|l| l.contains("unknown key grdi")).expect("the parser names the key")).unwrap();
    let rel = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/RELIABILITY.md")).unwrap();
    let line = rel.lines().find(|l| l.starts_with("| unknown top-level key")).expect("RELIABILITY.md has the unknown-key row");
    let doc = allowed(line.split(" | ").nth(2).unwrap()).unwrap();
    assert_eq!(doc, from_code, "docs/RELIABILITY.md's list of top-level keys must be the parser's");
}

/// The readers that take columns by name without the typed view, each table-agnostic:
/// they read whatever columns a table has, so no declared schema names them.
const UNTYPED_READERS: [(&str, &str); 4] = [
    ("store/mod.rs", "job_ids: the key column every table has"),
    ("verify/rerun.rs", "every column of any table, compared with a re-run's bit for bit"),
    ("sweep/refine.rs", "the columns a spec's [refine] on names, read by their stored type"),
    ("plot/data.rs", "every numeric column of any table, for --select and the axes"),
];

#[test]
fn tables_are_read_through_the_typed_view_of_their_declared_schema() {
    let mut found = Vec::new();
    for (module, path) in library_files() {
        let rel = path.strip_prefix(src()).unwrap().to_string_lossy().into_owned();
        if rel == "store/view.rs" || UNTYPED_READERS.iter().any(|(f, _)| *f == rel) {
            continue;
        }
        let text = code(&std::fs::read_to_string(&path).unwrap());
        if text.contains("column_by_name(") {
            found.push(format!("{} ({rel})", module.join("::")));
        }
    }
    let mut cli = std::fs::read_dir(src().join("cli")).unwrap().map(|e| e.unwrap().path()).collect::<Vec<_>>();
    cli.sort();
    for p in cli {
        if code(&std::fs::read_to_string(&p).unwrap()).contains("column_by_name(") {
            found.push(p.strip_prefix(src()).unwrap().display().to_string());
        }
    }
    assert!(
        found.is_empty(),
        "read a stored table through store::view::View (its declared schema), not by column_by_name: {found:#?}"
    );
}

#[test]
fn only_the_test_hooks_read_the_environment() {
    let mut files: Vec<PathBuf> = library_files().into_values().collect();
    files.extend(std::fs::read_dir(src().join("cli")).unwrap().map(|e| e.unwrap().path()));
    files.push(src().join("main.rs"));
    let found: Vec<String> = files
        .iter()
        .filter(|p| !p.ends_with("sweep/test_hooks.rs"))
        .filter(|p| {
            let t = code(&std::fs::read_to_string(p).unwrap());
            t.contains("env::var(") || t.contains("env::var_os(") || t.contains("GEARSWEEP_TEST_")
        })
        .map(|p| p.strip_prefix(src()).unwrap().display().to_string())
        .collect();
    assert!(found.is_empty(), "a test's environment is read in sweep/test_hooks.rs only: {found:#?}");
}
