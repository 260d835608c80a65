//! Each FMU's documentation/index.html, from the same sources as the repository's own
//! documentation: its sections of docs/model-reference.md (equations; every parameter
//! with unit, default, allowed range and provenance; the validity rules and warnings;
//! the timing rules), the variable tables of its own modelDescription (model_description::doc)
//! and its example, the experiment file packaging/experiments/examples/<model>.toml with
//! the figure of the packaged FMU's response to it (documentation/response.png).

use std::collections::HashSet;
use std::fs;
use std::path::Path;

use pulldown_cmark::{CowStr, Event, Options, Parser, Tag, TagEnd};

use crate::package::workspace_root;

/// The model reference, relative to the workspace.
pub const REFERENCE: &str = "docs/model-reference.md";

/// The numbered sections ("## 1. …" and "### 1.7 …") of a Markdown text: (number, text
/// from its heading up to the next heading of the same or a higher level).
pub fn numbered_sections(text: &str) -> Vec<(String, String)> {
    let mut heads = Vec::new(); // (line index, level, number)
    let lines: Vec<&str> = text.lines().collect();
    for (i, l) in lines.iter().enumerate() {
        let level = l.chars().take_while(|&c| c == '#').count();
        if !(2..=3).contains(&level) || !l[level..].starts_with(' ') {
            continue;
        }
        let number: String = l[level + 1..]
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        let number = number.trim_end_matches('.').to_string();
        if !number.is_empty() {
            heads.push((i, level, number));
        }
    }
    let mut out = Vec::new();
    for (j, (i, level, number)) in heads.iter().enumerate() {
        let end = heads[j + 1..]
            .iter()
            .chain(std::iter::once(&(lines.len(), 0, String::new())))
            .find(|(_, l, _)| *l <= *level)
            .map(|h| h.0)
            .unwrap_or(lines.len());
        // a top-level section's text runs to the next "## "; drop a trailing rule
        let body = lines[*i..end].join("\n");
        let body = body.trim_end().trim_end_matches("---").trim_end();
        out.push((number.clone(), format!("{body}\n")));
    }
    out
}

/// The sections `wanted` of the model reference, in that order.
pub fn reference_markdown(wanted: &[&str]) -> Result<String, String> {
    let path = workspace_root().join(REFERENCE);
    let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let all = numbered_sections(&text);
    let mut md = String::new();
    for w in wanted {
        let (_, body) = all
            .iter()
            .find(|(n, _)| n == w)
            .ok_or_else(|| format!("{REFERENCE} has no section §{w}"))?;
        md.push_str(body);
        md.push('\n');
    }
    Ok(md)
}

/// GitHub's anchor of a heading: lower case, punctuation dropped, spaces as '-'.
pub fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// Markdown (with tables) to HTML. Headings get GitHub's anchors, so the reference's
/// links between its sections keep working for the sections that are on the page; a
/// link to a section that is not, or to a file of the repository, becomes plain text
/// (the FMU does not carry them).
pub fn markdown_to_html(md: &str) -> String {
    let events: Vec<Event> = Parser::new_ext(md, Options::ENABLE_TABLES).collect();
    // the anchors of the headings on the page
    let mut ids = Vec::new();
    let mut text: Option<String> = None;
    for e in &events {
        match e {
            Event::Start(Tag::Heading { .. }) => text = Some(String::new()),
            Event::Text(t) | Event::Code(t) => {
                if let Some(s) = text.as_mut() {
                    s.push_str(t);
                }
            }
            Event::End(TagEnd::Heading(_)) => ids.push(slug(&text.take().unwrap_or_default())),
            _ => {}
        }
    }
    let have: HashSet<&String> = ids.iter().collect();
    let mut out = Vec::with_capacity(events.len());
    let mut heading = 0;
    let mut dropped_links = Vec::new(); // per open link: was it dropped?
    for e in events.iter().cloned() {
        match e {
            Event::Start(Tag::Heading {
                level,
                classes,
                attrs,
                ..
            }) => {
                out.push(Event::Start(Tag::Heading {
                    level,
                    id: Some(CowStr::from(ids[heading].clone())),
                    classes,
                    attrs,
                }));
                heading += 1;
            }
            Event::Start(Tag::Link { ref dest_url, .. }) => {
                let keep = match dest_url.strip_prefix('#') {
                    Some(anchor) => have.contains(&anchor.to_string()),
                    None => dest_url.contains("://"),
                };
                dropped_links.push(!keep);
                if keep {
                    out.push(e);
                }
            }
            Event::End(TagEnd::Link) => {
                if !dropped_links.pop().unwrap_or(false) {
                    out.push(e);
                }
            }
            e => out.push(e),
        }
    }
    let mut html = String::new();
    pulldown_cmark::html::push_html(&mut html, out.into_iter());
    html
}

/// The example of `model`, if packaging/experiments/examples/<model>.toml exists: the
/// file's text and the PNG of its first plot, run with the systems in `dist` (which must
/// hold this FMU and the systems the example names). Scratch files go to `work`.
pub fn example(model: &str, dist: &Path, work: &Path) -> Result<Option<(String, Vec<u8>)>, String> {
    let file = workspace_root()
        .join("packaging/experiments/examples")
        .join(format!("{model}.toml"));
    if !file.is_file() {
        return Ok(None);
    }
    let text = fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let exp = crate::experiment::Experiment::load(&file, dist)?;
    let out = work.join(model);
    let _ = fs::remove_dir_all(&out);
    fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let outcomes = crate::runner::run_all_quiet(vec![exp], &out)?;
    let png = outcomes
        .iter()
        .flat_map(|o| &o.files)
        .find(|f| f.ends_with(".png"))
        .ok_or_else(|| format!("{}: the example draws no [[plot]]", file.display()))?;
    let bytes = fs::read(out.join(png)).map_err(|e| format!("{png}: {e}"))?;
    Ok(Some((text, bytes)))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The page's own part: the reference sections, then the example with its figure.
pub fn body(model: &str, sections: &[&str], example: Option<&str>) -> Result<String, String> {
    let mut html = markdown_to_html(&reference_markdown(sections)?);
    if let Some(toml) = example {
        let fmpy = if toml.contains("In FMPy") || toml.contains("in FMPy") {
            " Comments in the file say how to do the same with FMPy."
        } else {
            ""
        };
        html.push_str(&format!(
            "<h2 id=\"example\">Example and expected response</h2>\n\
             <p>The figure is this FMU's response to the experiment file below, computed when the FMU was \
             packaged by running it (the file is <code>packaging/experiments/examples/{model}.toml</code> of \
             the project; <code>smafmu run</code> on it gives the same figure and its CSV).{fmpy}</p>\n\
             <p><img src=\"response.png\" alt=\"expected response of {model}\" style=\"max-width:100%\"></p>\n\
             <pre>{}</pre>\n",
            esc(toml)
        ));
    }
    Ok(html)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = "# Title\n\n## 1. First part\n\ntext [see 2](#2-second) and [1.1](#11-sub-a)\n\n\
                      ### 1.1 Sub a\n\nA | B\n--|--\n1 | 2\n\n### 1.2 Sub b\n\nb\n\n---\n\n## 2. Second\n\n\
                      two [file](../README.md) [web](https://example.org)\n";

    #[test]
    fn sections_run_to_the_next_heading_of_their_level() {
        let s = numbered_sections(MD);
        let names: Vec<&str> = s.iter().map(|x| x.0.as_str()).collect();
        assert_eq!(names, ["1", "1.1", "1.2", "2"]);
        assert!(
            s[0].1.contains("### 1.2 Sub b")
                && !s[0].1.contains("Second")
                && !s[0].1.contains("---")
        );
        assert!(s[1].1.contains("A | B") && !s[1].1.contains("Sub b"));
    }

    #[test]
    fn links_survive_only_to_what_is_on_the_page() {
        let s = numbered_sections(MD);
        let html = markdown_to_html(&s[0].1);
        assert!(html.contains("<h2 id=\"1-first-part\">"), "{html}");
        assert!(html.contains("<h3 id=\"11-sub-a\">"), "{html}");
        assert!(html.contains("<a href=\"#11-sub-a\">1.1</a>"), "{html}");
        assert!(html.contains("text see 2 and"), "{html}");
        assert!(html.contains("<table>"), "{html}");
        let two = markdown_to_html(&s[3].1);
        assert!(
            two.contains("two file <a href=\"https://example.org\">web</a>"),
            "{two}"
        );
    }

    #[test]
    fn slugs_are_githubs() {
        assert_eq!(slug("8. SmaWireActuator"), "8-smawireactuator");
        assert_eq!(
            slug("6. Timing rules (all FMUs)"),
            "6-timing-rules-all-fmus"
        );
        assert_eq!(
            slug("7. How the paper's flattened equations are read"),
            "7-how-the-papers-flattened-equations-are-read"
        );
    }
}
