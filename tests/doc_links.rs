//! Every relative link of the repository's Markdown files resolves: the file
//! it names exists, and a `#fragment` into a Markdown file names one of its
//! headings (GitHub's anchors: lower case, punctuation dropped, spaces as
//! hyphens, `-1`, `-2` … for repeated headings). Links inside code blocks
//! and code spans are not links; `http:`, `https:`, `mailto:` are not checked.

use std::collections::HashSet;
use std::fs;
use std::path::{Path, PathBuf};

/// The Markdown files below `dir`, without `target/` and hidden folders.
fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            if !name.starts_with('.') && name != "target" {
                markdown_files(&p, out);
            }
        } else if name.ends_with(".md") {
            out.push(p);
        }
    }
}

/// The lines outside fenced code blocks, with their 1-based numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut fenced = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            out.push((i + 1, line));
        }
    }
    out
}

/// GitHub's anchor for a heading's text.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, ' ' | '-' | '_'))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a Markdown text's headings.
fn anchors(text: &str) -> HashSet<String> {
    let mut out = HashSet::new();
    for (_, line) in prose_lines(text) {
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if !(1..=6).contains(&hashes) || !line[hashes..].starts_with(' ') {
            continue;
        }
        let base = slug(line[hashes..].trim_end_matches('#'));
        let mut anchor = base.clone();
        let mut n = 0;
        while !out.insert(anchor.clone()) {
            n += 1;
            anchor = format!("{base}-{n}");
        }
    }
    out
}

/// A line without its code spans (`` `...` ``).
fn without_code_spans(line: &str) -> String {
    let mut out = String::new();
    for (k, part) in line.split('`').enumerate() {
        if k % 2 == 0 {
            out.push_str(part);
        }
    }
    out
}

/// The destinations of a line's inline links, `[text](destination)`.
fn link_destinations(line: &str) -> Vec<String> {
    let line = without_code_spans(line);
    let mut out = Vec::new();
    let mut rest = line.as_str();
    while let Some(k) = rest.find("](") {
        rest = &rest[k + 2..];
        if let Some(end) = rest.find(')') {
            let dest = rest[..end].trim();
            if !dest.is_empty() && !dest.contains(char::is_whitespace) {
                out.push(dest.to_string());
            }
            rest = &rest[end..];
        }
    }
    out
}

/// The broken links of one file, as `file:line: destination (why)`.
fn broken_links(root: &Path, file: &Path) -> Vec<String> {
    let text = fs::read_to_string(file).unwrap();
    let shown = file
        .strip_prefix(root)
        .unwrap_or(file)
        .display()
        .to_string();
    let mut broken = Vec::new();
    for (n, line) in prose_lines(&text) {
        for dest in link_destinations(line) {
            if ["http:", "https:", "mailto:"]
                .iter()
                .any(|s| dest.starts_with(s))
            {
                continue;
            }
            let (path, fragment) = match dest.split_once('#') {
                Some((p, f)) => (p, Some(f)),
                None => (dest.as_str(), None),
            };
            let target = if path.is_empty() {
                file.to_path_buf()
            } else {
                file.parent().unwrap().join(path)
            };
            if !target.exists() {
                broken.push(format!("{shown}:{n}: {dest} (no such file)"));
                continue;
            }
            let Some(fragment) = fragment else { continue };
            if target.extension().is_some_and(|e| e == "md") {
                let headings = anchors(&fs::read_to_string(&target).unwrap());
                if !headings.contains(fragment) {
                    broken.push(format!("{shown}:{n}: {dest} (no such heading)"));
                }
            }
        }
    }
    broken
}

#[test]
fn every_relative_link_of_the_markdown_files_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    markdown_files(root, &mut files);
    assert!(
        files.iter().any(|f| f.ends_with("README.md")) && files.len() >= 5,
        "expected README.md and docs/: {files:?}"
    );
    let broken: Vec<String> = files.iter().flat_map(|f| broken_links(root, f)).collect();
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn the_readme_stays_short_and_the_reference_lives_in_docs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = fs::read_to_string(root.join("README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(lines < 300, "README.md has {lines} lines (at most 299)");
    for doc in ["architecture", "commands", "formats", "algorithm", "live"] {
        let link = format!("docs/{doc}.md");
        assert!(readme.contains(&link), "README.md does not link {link}");
    }
}

#[test]
fn the_checker_finds_what_is_broken() {
    assert_eq!(
        slug("The example controller: `revctl simulate --publish`"),
        "the-example-controller-revctl-simulate---publish"
    );
    assert_eq!(
        slug("Configuration (`config/daemon.toml`)"),
        "configuration-configdaemontoml"
    );
    let a = anchors("# A\n```\n# not a heading\n```\n## JSON layout\n### JSON layout\n");
    let want: HashSet<String> = ["a", "json-layout", "json-layout-1"]
        .map(String::from)
        .into();
    assert_eq!(a, want);
    assert_eq!(
        link_destinations("see [x](a.md#b), `[y](code)` and [`z`](#c) or [w](https://e.org)"),
        ["a.md#b", "#c", "https://e.org"]
    );
    let dir = std::env::temp_dir().join(format!("revctl-doc-links-{}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let f = dir.join("x.md");
    fs::write(
        &f,
        "# Top\n[ok](#top) [gone](missing.md) [bad](#nowhere) [self](x.md#top)\n",
    )
    .unwrap();
    let broken = broken_links(&dir, &f);
    fs::remove_dir_all(&dir).unwrap();
    assert_eq!(
        broken,
        [
            "x.md:2: missing.md (no such file)",
            "x.md:2: #nowhere (no such heading)"
        ]
    );
}
