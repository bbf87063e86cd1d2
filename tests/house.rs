//! House rules for the documentation, checked by reading files (no build, no run):
//!
//! * `README.md` is a landing page: at most 200 lines.
//! * Every markdown link and image in `README.md` and `docs/*.md` points to a file of the
//!   repository that exists.
//! * No comment in a `.rs` file, and no page, cites a file outside the repository (the paper
//!   notes, `../shared`, the design page); every `docs/…` file a comment cites exists, and every
//!   reading of `docs/reproduction.md` a comment cites by number is written out there.
//! * `docs/crates.dot`'s solid edges are the `[dependencies]` of the workspace's `Cargo.toml`
//!   files, for the crates it draws, and `docs/crates.svg` is that source rendered, so the
//!   picture cannot drift from `cargo tree`.
//!
//! This file names the forbidden citations itself, so it is not scanned for them.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Citations of files outside the repository (the paper notes and the design page live beside
/// it, not in it).
const OUTSIDE: [&str; 3] = ["PAPER-NOTES", "../shared", "DESIGN.md"];

const README_MAX_LINES: usize = 200;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is inside the workspace").to_path_buf()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn relative(path: &Path) -> String {
    path.strip_prefix(root()).unwrap_or(path).display().to_string()
}

/// The files under `dir` whose name ends with `suffix`, skipping build outputs and checkouts.
fn files(dir: &Path, suffix: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            if !matches!(name.as_str(), "target" | "node_modules" | ".git") && !name.starts_with('.') {
                files(&path, suffix, out);
            }
        } else if name.ends_with(suffix) {
            out.push(path);
        }
    }
}

/// The pages: `README.md` and `docs/*.md`.
fn pages() -> Vec<PathBuf> {
    let mut pages = vec![root().join("README.md")];
    let mut docs = Vec::new();
    files(&root().join("docs"), ".md", &mut docs);
    docs.sort();
    pages.extend(docs);
    pages
}

/// The targets of a page's markdown links and images, with their line numbers: fenced code
/// blocks and inline code are not markdown, so they are left out.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut targets = Vec::new();
    let mut fenced = false;
    for (n, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        // Inline code spans out: every other piece between backticks.
        let prose: String = line.split('`').step_by(2).collect::<Vec<_>>().join(" ");
        let mut rest = prose.as_str();
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let Some(end) = rest.find(')') else { break };
            let target = rest[..end].split_whitespace().next().unwrap_or("").to_owned();
            targets.push((n + 1, target));
            rest = &rest[end..];
        }
    }
    targets
}

/// Where the lexer of [`comments`] is.
#[derive(Clone, Copy, PartialEq)]
enum Lexed {
    Code,
    Line,
    Block(u32),
    Str,
    Raw(usize),
}

/// In code, at `chars[i]`: what starts there (a comment, a string, a raw string, or nothing), and
/// the index of the last character it takes (a character literal is skipped whole).
fn in_code(chars: &[char], i: usize) -> (Lexed, usize) {
    let at = |k: usize| chars.get(k).copied().unwrap_or('\0');
    let word_before = i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
    match chars[i] {
        '/' if at(i + 1) == '/' => (Lexed::Line, i + 1),
        '/' if at(i + 1) == '*' => (Lexed::Block(1), i + 1),
        '"' => (Lexed::Str, i),
        'r' if !word_before && matches!(at(i + 1), '#' | '"') => {
            let hashes = chars[i + 1..].iter().take_while(|&&h| h == '#').count();
            if at(i + 1 + hashes) == '"' { (Lexed::Raw(hashes), i + 1 + hashes) } else { (Lexed::Code, i) }
        }
        // A character literal ('x', '\n', '\''), or else a lifetime.
        '\'' if at(i + 1) == '\\' => (Lexed::Code, (i + 3..chars.len()).find(|&k| chars[k] == '\'').unwrap_or(chars.len())),
        '\'' if at(i + 2) == '\'' => (Lexed::Code, i + 2),
        _ => (Lexed::Code, i),
    }
}

/// The comment text of a Rust source, by line: `//` comments and `/* */` blocks (nested), outside
/// string, raw string and character literals.
fn comments(source: &str) -> Vec<(usize, String)> {
    let chars: Vec<char> = source.chars().collect();
    let at = |k: usize| chars.get(k).copied().unwrap_or('\0');
    let (mut state, mut line, mut i) = (Lexed::Code, 1, 0);
    let mut texts: Vec<(usize, String)> = Vec::new();
    let mut push = |line: usize, c: char| match texts.last_mut() {
        Some((l, t)) if *l == line => t.push(c),
        _ => texts.push((line, c.to_string())),
    };
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            if state == Lexed::Line {
                state = Lexed::Code;
            }
        } else {
            match state {
                Lexed::Code => (state, i) = in_code(&chars, i),
                Lexed::Line => push(line, c),
                Lexed::Block(depth) if c == '*' && at(i + 1) == '/' => {
                    state = if depth == 1 { Lexed::Code } else { Lexed::Block(depth - 1) };
                    i += 1;
                }
                Lexed::Block(depth) if c == '/' && at(i + 1) == '*' => {
                    state = Lexed::Block(depth + 1);
                    i += 1;
                }
                Lexed::Block(_) => push(line, c),
                Lexed::Str if c == '\\' => i += 1,
                Lexed::Str if c == '"' => state = Lexed::Code,
                Lexed::Raw(hashes) if c == '"' && chars[i + 1..].iter().take(hashes).all(|&h| h == '#') && chars.len() > i + hashes => {
                    state = Lexed::Code;
                    i += hashes;
                }
                Lexed::Str | Lexed::Raw(_) => {}
            }
        }
        i += 1;
    }
    texts.retain(|(_, t)| !t.trim().is_empty());
    texts
}

/// The readings `docs/reproduction.md` writes out: its `### Reading N:` headings.
fn readings() -> BTreeSet<u32> {
    read(&root().join("docs/reproduction.md"))
        .lines()
        .filter_map(|l| l.strip_prefix("### Reading ")?.split(':').next()?.trim().parse().ok())
        .collect()
}

/// The numbers of the readings cited right after `docs/reproduction.md` in `after`:
/// ", reading 3", ", readings 7 and 8".
fn cited_readings(after: &str) -> Vec<u32> {
    let Some(rest) = after.strip_prefix(", reading") else { return Vec::new() };
    let rest = rest.strip_prefix('s').unwrap_or(rest);
    let list: String = rest.chars().take_while(|c| c.is_ascii_digit() || matches!(c, ' ' | ',') || c.is_alphabetic()).collect();
    list.replace(" and ", ",").split(',').filter_map(|w| w.trim().parse().ok()).collect()
}

#[test]
fn the_readme_is_a_landing_page() {
    let lines = read(&root().join("README.md")).lines().count();
    assert!(lines <= README_MAX_LINES, "README.md has {lines} lines, more than {README_MAX_LINES}: the rest belongs in docs/");
}

#[test]
fn every_link_and_image_of_the_pages_points_to_a_file_that_exists() {
    let root = root();
    let mut broken = Vec::new();
    for page in pages() {
        let dir = page.parent().expect("a page has a folder");
        for (line, target) in link_targets(&read(&page)) {
            if target.is_empty() || target.starts_with('#') || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let file = target.split('#').next().unwrap_or("");
            let path = dir.join(file);
            let inside = path.canonicalize().is_ok_and(|p| p.starts_with(root.canonicalize().expect("the root exists")));
            if !inside {
                broken.push(format!("{}:{line}: ({target}) is not a file of the repository", relative(&page)));
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n  {}", broken.join("\n  "));
}

#[test]
fn no_comment_or_page_cites_a_file_outside_the_repository_or_a_page_that_does_not_exist() {
    let root = root();
    let known = readings();
    assert!(known.len() >= 12, "docs/reproduction.md writes out {} readings (`### Reading N:`)", known.len());
    let mut sources = Vec::new();
    files(&root, ".rs", &mut sources);
    sources.sort();
    let this_file = Path::new(file!()).file_name().expect("a file name");
    let mut wrong = Vec::new();
    for source in sources.iter().filter(|s| s.file_name() != Some(this_file)) {
        for (line, comment) in comments(&read(source)) {
            let at = format!("{}:{line}", relative(source));
            for outside in OUTSIDE.iter().filter(|o| comment.contains(*o)) {
                wrong.push(format!("{at}: cites {outside}, which is not in the repository"));
            }
            let mut rest = comment.as_str();
            while let Some(i) = rest.find("docs/") {
                let cited: String = rest[i..].chars().take_while(|c| c.is_alphanumeric() || matches!(c, '/' | '.' | '-' | '_' | '*')).collect();
                let cited = cited.trim_end_matches('.');
                if cited.contains('.') && !cited.contains('*') && !root.join(cited).is_file() {
                    wrong.push(format!("{at}: cites {cited}, which does not exist"));
                }
                if cited == "docs/reproduction.md" {
                    for n in cited_readings(&rest[i + cited.len()..]).into_iter().filter(|n| !known.contains(n)) {
                        wrong.push(format!("{at}: cites reading {n} of docs/reproduction.md, which has no `### Reading {n}:`"));
                    }
                }
                rest = &rest[i + cited.len()..];
            }
        }
    }
    for page in pages() {
        for (n, line) in read(&page).lines().enumerate() {
            for outside in OUTSIDE.iter().filter(|o| line.contains(*o)) {
                wrong.push(format!("{}:{}: cites {outside}, which is not in the repository", relative(&page), n + 1));
            }
        }
    }
    assert!(wrong.is_empty(), "citations that do not resolve:\n  {}", wrong.join("\n  "));
}

/// `[dependencies]` of a `Cargo.toml`: the package's name and its dependencies' names.
fn dependencies(manifest: &str) -> (String, BTreeSet<String>) {
    let (mut name, mut deps, mut section) = (String::new(), BTreeSet::new(), String::new());
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            section = line.to_owned();
        } else if let Some((key, value)) = line.split_once('=') {
            let key = key.trim();
            if section == "[package]" && key == "name" {
                name = value.trim().trim_matches('"').to_owned();
            } else if section == "[dependencies]" && !key.starts_with('#') {
                deps.insert(key.split('.').next().unwrap_or(key).to_owned());
            }
        }
    }
    (name, deps)
}

#[test]
fn the_crate_picture_is_the_workspaces_dependency_graph() {
    let root = root();
    let workspace = read(&root.join("Cargo.toml"));
    let members_line = workspace.lines().find(|l| l.trim_start().starts_with("members")).expect("the workspace lists its members");
    let members: Vec<&str> = members_line.split('"').skip(1).step_by(2).collect();
    assert!(members.len() >= 10, "members: {members:?}");
    let dot = read(&root.join("docs/crates.dot"));
    let (mut nodes, mut drawn) = (BTreeSet::new(), BTreeSet::new());
    for line in dot.lines().map(str::trim).filter(|l| !l.starts_with("//")) {
        let Some((from, rest)) = line.split_once("->") else { continue };
        let to = rest.split(['[', ';']).next().unwrap_or("");
        let (from, to) = (from.trim().trim_matches('"').to_owned(), to.trim().trim_matches('"').to_owned());
        nodes.insert(from.clone());
        nodes.insert(to.clone());
        if !rest.contains("dashed") {
            drawn.insert((from, to));
        }
    }
    let mut declared = BTreeSet::new();
    for member in members {
        let (name, deps) = dependencies(&read(&root.join(member).join("Cargo.toml")));
        assert!(nodes.contains(&name), "docs/crates.dot does not draw the workspace's crate `{name}` ({member})");
        declared.extend(deps.into_iter().filter(|d| nodes.contains(d)).map(|d| (name.clone(), d)));
    }
    // The picture is the rendered source: every edge of the SVG (`<title>a&#45;&gt;b</title>`)
    // is an edge of the .dot, and back.
    let svg = read(&root.join("docs/crates.svg"));
    let rendered: BTreeSet<(String, String)> = svg
        .split("<title>")
        .skip(1)
        .filter_map(|t| t.split("</title>").next())
        .filter_map(|t| t.replace("&#45;", "-").split_once("-&gt;").map(|(a, b)| (a.to_owned(), b.to_owned())))
        .collect();
    let all_edges: BTreeSet<(String, String)> = dot
        .lines()
        .map(str::trim)
        .filter(|l| !l.starts_with("//"))
        .filter_map(|l| l.split_once("->").map(|(a, r)| (a.trim().trim_matches('"').to_owned(), r.split(['[', ';']).next().unwrap_or("").trim().trim_matches('"').to_owned())))
        .collect();
    assert_eq!(rendered, all_edges, "docs/crates.svg is not docs/crates.dot rendered: `dot -Tsvg docs/crates.dot -o docs/crates.svg`");
    let missing: Vec<_> = declared.difference(&drawn).map(|(a, b)| format!("{a} -> {b}")).collect();
    let extra: Vec<_> = drawn.difference(&declared).map(|(a, b)| format!("{a} -> {b}")).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "docs/crates.dot against the Cargo.toml files (solid edges are [dependencies]; re-render with `dot -Tsvg docs/crates.dot -o docs/crates.svg`):\n  not drawn: {missing:?}\n  drawn but not a dependency: {extra:?}"
    );
}

#[test]
fn the_parsers_see_what_they_should() {
    assert_eq!(link_targets("see [a](docs/a.md#x) and ![b](b.png \"t\") `[c](no.md)`\n```\n[d](no.md)\n```"), [(1, "docs/a.md#x".to_owned()), (1, "b.png".to_owned())]);
    let source = "let s = \"// not a comment\"; // a comment\n/* one\ntwo */ x\nlet c = '\"'; let q = '\\''; // after a quote\nlet r = r#\"a \" // raw\"#; // after a raw string\nlet m = \"multi\n// line\"; fn f<'a>(x: &'a str) {} // a lifetime";
    let texts: Vec<(usize, String)> = comments(source).into_iter().map(|(n, t)| (n, t.trim().to_owned())).collect();
    let expected: Vec<(usize, String)> =
        [(1, "a comment"), (2, "one"), (3, "two"), (4, "after a quote"), (5, "after a raw string"), (7, "a lifetime")].into_iter().map(|(n, t)| (n, t.to_owned())).collect();
    assert_eq!(texts, expected);
    assert_eq!(cited_readings(", readings 7 and 8): the angle loop"), [7, 8]);
    assert_eq!(cited_readings(", reading 12)."), [12]);
    assert_eq!(cited_readings("): settling"), Vec::<u32>::new());
}
