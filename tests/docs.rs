//! The documentation holds together: every relative link and image in README.md and docs/
//! resolves to a file of the repository (and its `#anchor` to a heading there), no link leaves
//! the repository, every page of docs/ is reachable from README, nothing cites the notes file a
//! clone does not have, and every reference from the code to a section of the docs
//! (`docs/<page>.md, "Heading"`) names a page and a heading that exist.
use std::collections::HashSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every Markdown file under docs/.
fn pages() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    let mut out = vec![root().join("README.md")];
    walk(&root().join("docs"), &mut out);
    out.sort();
    out
}

/// The text outside fenced code blocks and inline code.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            for (i, part) in line.split('`').enumerate() {
                if i % 2 == 0 {
                    out.push_str(part);
                }
            }
            out.push('\n');
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, punctuation but `-` and `_` dropped, spaces as `-`.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == '-' || *c == '_' || *c == ' ')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The headings of a page (outside code blocks), as written.
fn headings(text: &str) -> Vec<String> {
    let mut fenced = false;
    let mut out = Vec::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced && line.starts_with('#') {
            out.push(line.trim_start_matches('#').trim().to_string());
        }
    }
    out
}

/// The targets of `[text](target)` and `![alt](target)` links in prose.
fn links(text: &str) -> Vec<String> {
    let p = prose(text);
    let mut out = Vec::new();
    let mut rest = p.as_str();
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        if let Some(end) = after.find(')') {
            out.push(after[..end].trim().to_string());
        }
        rest = &rest[i + 2..];
    }
    out
}

#[test]
fn every_link_resolves_inside_the_repository() {
    let root = root().canonicalize().unwrap();
    let mut problems = Vec::new();
    let mut linked: HashSet<PathBuf> = HashSet::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        let name = page.strip_prefix(&root).unwrap_or(&page).display().to_string();
        if text.contains("NEE-NOTES") {
            problems.push(format!("{name}: cites NEE-NOTES, which a clone does not have"));
        }
        for target in links(&text) {
            if target.starts_with("http://") || target.starts_with("https://") || target.starts_with("mailto:") {
                continue;
            }
            let (path, fragment) = target.split_once('#').map_or((target.as_str(), None), |(p, f)| (p, Some(f)));
            let file = if path.is_empty() { page.clone() } else { page.parent().unwrap().join(path) };
            let Ok(resolved) = file.canonicalize() else {
                problems.push(format!("{name}: link to {target}: no such file"));
                continue;
            };
            if !resolved.starts_with(&root) {
                problems.push(format!("{name}: link to {target} leaves the repository"));
                continue;
            }
            linked.insert(resolved.clone());
            if let Some(fragment) = fragment {
                let target_text = std::fs::read_to_string(&resolved).unwrap_or_default();
                if !headings(&target_text).iter().any(|h| anchor(h) == fragment) {
                    problems.push(format!("{name}: link to {target}: no heading with that anchor"));
                }
            }
        }
    }
    // Every page of docs/ is reachable: linked from some page (README links the top ones).
    for page in pages().into_iter().skip(1) {
        if !linked.contains(&page.canonicalize().unwrap()) {
            problems.push(format!("{}: no page links to it", page.display()));
        }
    }
    assert!(problems.is_empty(), "{} documentation problems:\n  {}", problems.len(), problems.join("\n  "));
}

/// Code comments cite the docs as `docs/<page>.md, "Heading"` (or without the comma): the
/// page and the heading (up to a parenthesised flag) must exist.
#[test]
fn code_references_to_the_docs_name_real_sections() {
    let root = root();
    let mut problems = Vec::new();
    let mut files = Vec::new();
    for dir in ["src", "shaders", "tests", "xtask/src", "examples"] {
        let mut stack = vec![root.join(dir)];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "rs" || x == "glsl") {
                    files.push(p);
                }
            }
        }
    }
    let mut checked = 0;
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        // The comments (whole comment lines and the tails of lines), joined, so a reference
        // broken over two lines is still one.
        let joined: String = text
            .lines()
            .filter_map(|l| l.find("//").map(|i| &l[i..]))
            .map(|l| l.trim_start_matches("//!").trim_start_matches("///").trim_start_matches("//").trim())
            .collect::<Vec<_>>()
            .join(" ");
        let mut rest = joined.as_str();
        while let Some(i) = rest.find("docs/") {
            let after = &rest[i..];
            let end = after.find(".md").map(|e| e + 3);
            rest = &rest[i + 5..];
            let Some(end) = end else { continue };
            let page = &after[..end];
            if page.contains(' ') || page.contains('"') || page.contains('<') {
                continue;
            }
            let page_path = root.join(page);
            let Ok(page_text) = std::fs::read_to_string(&page_path) else {
                problems.push(format!("{}: {page}: no such page", f.display()));
                continue;
            };
            let tail = after[end..].trim_start_matches(',').trim_start();
            if let Some(quoted) = tail.strip_prefix('"').and_then(|t| t.split_once('"')).map(|(q, _)| q) {
                let wanted = quoted.trim();
                let found = headings(&page_text).iter().any(|h| h == wanted || h.starts_with(&format!("{wanted} (")));
                if !found {
                    problems.push(format!("{}: {page}, \"{wanted}\": no such heading", f.display()));
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 20, "only {checked} references found: the scan is broken");
    assert!(problems.is_empty(), "{} stale references:\n  {}", problems.len(), problems.join("\n  "));
}

/// docs/settings.md's table of render keys is the one the declarations make (`cargo xtask
/// settings-doc` writes it), and every other key the page lists is a view key.
#[test]
fn the_settings_page_lists_every_key() {
    let page = std::fs::read_to_string(root().join("docs/settings.md")).unwrap();
    let made = neelab::cli::keys::with_settings_table(&page).unwrap();
    assert!(
        made == page,
        "docs/settings.md's keys' table differs from the declarations: run `cargo xtask settings-doc`"
    );
    let keys: Vec<&str> = neelab::cli::keys::render_keys().iter().map(|k| k.key).collect();
    assert!(keys.len() > 30 && keys.contains(&"tmax_epsilon") && keys.contains(&"camera_from"), "{keys:?}");
    let listed: Vec<String> = page
        .lines()
        .filter(|l| l.starts_with("| `"))
        .flat_map(|l| {
            l.split('|')
                .nth(1)
                .unwrap_or("")
                .split(',')
                .map(|k| k.split(" (also").next().unwrap().trim().trim_matches('`').to_string())
                .collect::<Vec<_>>()
        })
        .collect();
    let view_keys = [
        "view",
        "mapping",
        "exposure",
        "nan_highlight",
        "overlay",
        "record_all_aovs",
        "compare",
        "render_scale",
        "b.KEY",
    ];
    for key in &listed {
        let known = keys.contains(&key.as_str()) || view_keys.contains(&key.as_str());
        assert!(known, "docs/settings.md lists `{key}`, which no parser knows");
    }
}
