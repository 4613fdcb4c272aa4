//! The notes under `docs/` that comments cite must exist, so that the citations cannot rot.
//!
//! Every text file of the source tree (`crates/`, `src/`, `tests/`, `bench/`, `examples/`,
//! `scripts/`, `docs/` itself, the root README and the OpenAPI document) is scanned for
//! citations of the form `docs/<path>.md`, optionally followed by a section, `§N`, an item of
//! that section's numbered list (`§N, rule M` / `test M` / `item M`) and a quoted heading or
//! label (`"Reference values"`). The test fails when the cited file is missing, when it has no
//! heading numbered N, when that section has no list item M, or when no heading or bold label
//! of the file holds the quoted text.
//! A second test refuses citations of the shared specs by bare name (`cook_torrance.md`,
//! `formats.md`, `models/README.md`, `../shared/...`), which a clone cannot follow.

use std::fs;
use std::path::{Path, PathBuf};

/// The workspace root (this crate lives in `crates/brdf`).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("workspace root")
}

/// Where citations are looked for, relative to the root.
const SCANNED: &[&str] = &[
    "crates",
    "src",
    "tests",
    "bench",
    "examples",
    "scripts",
    "docs",
    "README.md",
    "openapi/openapi.json",
];

/// File types that carry comments or documentation text.
const EXTENSIONS: &[&str] = &["rs", "py", "sh", "toml", "json", "md", "yml", "yaml"];

/// Paths (relative to the root, '/'-separated) whose bare spec citations are not yet repointed:
/// `src/` is being restructured and gets `scripts/repoint_spec_citations.sed` afterwards. Remove
/// an entry once the script has run on it. Citations of `docs/` in them are still checked.
const NOT_YET_REPOINTED: &[&str] = &[];

/// The shared specs' file names, which must only be cited through `docs/`.
const SPEC_NAMES: &[&str] = &[
    "lambert.md",
    "phong.md",
    "blinn_phong.md",
    "cook_torrance.md",
    "ward.md",
    "ashikhmin_shirley.md",
    "bagher_sgd.md",
    "low_smooth.md",
    "low_microfacet.md",
    "guo_retro.md",
    "formats.md",
    "api.md",
    "models/README.md",
];

fn collect(path: &Path, out: &mut Vec<PathBuf>) {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if name == "target" || name.starts_with('.') || name == "__pycache__" {
        return;
    }
    if path.is_dir() {
        let mut entries: Vec<PathBuf> = fs::read_dir(path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .map(|e| e.expect("directory entry").path())
            .collect();
        entries.sort();
        for entry in entries {
            collect(&entry, out);
        }
    } else if path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| EXTENSIONS.contains(&e))
    {
        out.push(path.to_path_buf());
    }
}

/// The scanned files, as (path relative to the root, text).
fn sources() -> Vec<(String, String)> {
    let root = root();
    let mut files = Vec::new();
    for entry in SCANNED {
        let p = root.join(entry);
        if p.exists() {
            collect(&p, &mut files);
        }
    }
    files
        .into_iter()
        .filter_map(|p| {
            let rel = p
                .strip_prefix(&root)
                .expect("under the root")
                .to_string_lossy()
                .replace('\\', "/");
            // Binary or non-UTF-8 files carry no citations.
            fs::read_to_string(&p).ok().map(|text| (rel, text))
        })
        .collect()
}

/// The file's lines with comment markers removed and joined with spaces, so that a citation
/// wrapped across comment lines reads as one phrase. Code lines end a comment block.
fn flattened(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        let body = ["//!", "///", "//", "#"]
            .iter()
            .find_map(|m| t.strip_prefix(m))
            .unwrap_or(t);
        if body.trim().is_empty() {
            out.push('\n');
        } else {
            out.push_str(body.trim());
            out.push(' ');
        }
    }
    out
}

/// One citation: the cited file, a section number, a list item number, a quoted text.
#[derive(Debug, PartialEq)]
struct Citation {
    file: String,
    section: Option<u32>,
    item: Option<u32>,
    quoted: Option<String>,
}

fn leading_number(s: &str) -> Option<(u32, &str)> {
    let end = s
        .char_indices()
        .find(|(_, c)| !c.is_ascii_digit())
        .map_or(s.len(), |(i, _)| i);
    s[..end].parse().ok().map(|n| (n, &s[end..]))
}

/// Skips a closing backtick, a comma or colon, and spaces.
fn skip_separators(s: &str) -> &str {
    s.trim_start_matches(['`', ',', ':', ' '])
}

/// Every `docs/...md` citation in `text` (already flattened).
fn citations(text: &str) -> Vec<Citation> {
    let mut found = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find("docs/") {
        let after = &rest[start..];
        rest = &after["docs/".len()..];
        let Some(end) = after.find(".md") else {
            break;
        };
        let path = &after[..end + ".md".len()];
        if path.contains(|c: char| !(c.is_ascii_alphanumeric() || "/_-.".contains(c))) {
            continue;
        }
        let mut tail = skip_separators(&after[path.len()..]);
        let mut section = None;
        let mut item = None;
        if let Some(s) = tail.strip_prefix('§') {
            if let Some((n, t)) = leading_number(s) {
                section = Some(n);
                tail = skip_separators(t);
                for word in ["rule ", "test ", "item "] {
                    if let Some((m, t2)) = tail.strip_prefix(word).and_then(leading_number) {
                        item = Some(m);
                        tail = skip_separators(t2);
                    }
                }
            }
        }
        let quoted = tail
            .strip_prefix('"')
            .and_then(|q| q.find('"').map(|e| q[..e].to_string()));
        found.push(Citation {
            file: path.to_string(),
            section,
            item,
            quoted,
        });
    }
    found
}

/// The text of section N: from the heading `#… N. …` to the next heading of the same or a
/// higher level.
fn section(doc: &str, n: u32) -> Option<String> {
    let lines: Vec<&str> = doc.lines().collect();
    let level = |l: &str| l.chars().take_while(|&c| c == '#').count();
    let start = lines.iter().position(|l| {
        let hashes = level(l);
        hashes > 0
            && l[hashes..]
                .trim_start()
                .trim_start_matches('§')
                .strip_prefix(&format!("{n}."))
                .is_some()
    })?;
    let own = level(lines[start]);
    let end = lines[start + 1..]
        .iter()
        .position(|l| (1..=own).contains(&level(l)))
        .map_or(lines.len(), |p| start + 1 + p);
    Some(lines[start..end].join("\n"))
}

/// What a quoted name may refer to: the headings and the bold (`**…**`) labels of a note.
fn labels(doc: &str) -> Vec<String> {
    let mut found = Vec::new();
    for line in doc.lines() {
        if line.starts_with('#') {
            found.push(squeeze(line.trim_start_matches('#')));
        }
    }
    for (i, span) in doc.split("**").enumerate() {
        if i % 2 == 1 {
            found.push(squeeze(span));
        }
    }
    found
}

fn squeeze(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// What is wrong with one citation, if anything.
fn check(root: &Path, c: &Citation) -> Option<String> {
    let Ok(doc) = fs::read_to_string(root.join(&c.file)) else {
        return Some(format!("{} does not exist", c.file));
    };
    let scope = match c.section {
        None => doc.clone(),
        Some(n) => match section(&doc, n) {
            Some(s) => s,
            None => return Some(format!("{} has no section {n}", c.file)),
        },
    };
    if let (Some(n), Some(m)) = (c.section, c.item) {
        if !scope.lines().any(|l| l.starts_with(&format!("{m}. "))) {
            return Some(format!("{} §{n} has no numbered item {m}", c.file));
        }
    }
    if let Some(q) = &c.quoted {
        let q = squeeze(q);
        if !labels(&doc).iter().any(|l| l.contains(&q)) {
            return Some(format!("{} has no heading or bold label \"{q}\"", c.file));
        }
    }
    None
}

#[test]
fn cited_notes_and_sections_exist() {
    let root = root();
    let mut problems = Vec::new();
    let mut checked = 0;
    for (rel, text) in sources() {
        if rel == "crates/brdf/tests/doc_citations.rs" {
            continue;
        }
        for c in citations(&flattened(&text)) {
            checked += 1;
            if let Some(p) = check(&root, &c) {
                problems.push(format!("{rel}: {p}"));
            }
        }
    }
    // The tree cites its notes well over a hundred times; far fewer means the scan is broken.
    assert!(checked > 100, "only {checked} citations found");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// Whether a spec name preceded by `before` cites the shared spec rather than a note under
/// `docs/`: a bare name, or one under `models/` or `shared/` outside `docs/`. Names that are
/// the tail of a longer one (`blinn_phong.md` ends in `phong.md`) or that sit in another
/// folder of the repository (`bench/results/…`) are not spec citations.
fn is_bare_citation(before: &str) -> bool {
    match before.chars().next_back() {
        Some(c) if c.is_ascii_alphanumeric() || c == '_' || c == '.' || c == '-' => false,
        Some('/') => {
            !(before.ends_with("docs/") || before.ends_with("docs/models/"))
                && (before.ends_with("models/") || before.ends_with("shared/"))
        }
        _ => true,
    }
}

#[test]
fn shared_specs_are_cited_through_docs() {
    let mut problems = Vec::new();
    for (rel, text) in sources() {
        if rel == "crates/brdf/tests/doc_citations.rs"
            || rel.starts_with("docs/")
            || NOT_YET_REPOINTED.iter().any(|p| rel.starts_with(p))
        {
            continue;
        }
        for (n, line) in text.lines().enumerate() {
            for name in SPEC_NAMES {
                for (at, _) in line.match_indices(name) {
                    if !is_bare_citation(&line[..at]) {
                        continue;
                    }
                    problems.push(format!(
                        "{rel}:{}: `{name}` is not cited under docs/",
                        n + 1
                    ));
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn parser_reads_the_citation_forms_in_use() {
    let text = flattened(
        "// a (`docs/formats.md` §3, \"Reference\n// values\") and\n\
         // docs/models/README.md §5, test 4 and `docs/models/ward.md`, \"Formula\".",
    );
    let got = citations(&text);
    assert_eq!(
        got,
        vec![
            Citation {
                file: "docs/formats.md".into(),
                section: Some(3),
                item: None,
                quoted: Some("Reference values".into()),
            },
            Citation {
                file: "docs/models/README.md".into(),
                section: Some(5),
                item: Some(4),
                quoted: None,
            },
            Citation {
                file: "docs/models/ward.md".into(),
                section: None,
                item: None,
                quoted: Some("Formula".into()),
            },
        ]
    );
    assert!(is_bare_citation("see `"));
    assert!(is_bare_citation("../shared/"));
    assert!(is_bare_citation("../shared/models/"));
    assert!(is_bare_citation("(`models/"));
    assert!(!is_bare_citation("`docs/"));
    assert!(!is_bare_citation("`docs/models/"));
    assert!(!is_bare_citation("blinn_"));
    assert!(!is_bare_citation("bench/results/"));
    let doc = "# T\n## 1. A\ntext\n1. one\n### sub\n## 2. B\n2. two\n";
    assert!(section(doc, 1).is_some_and(|s| s.contains("sub") && !s.contains("two")));
    assert!(section(doc, 3).is_none());
}
