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
    Ok(reference_parts(wanted)?
        .into_iter()
        .map(|(_, body)| body + "\n")
        .collect())
}

/// The model reference's numbered sections.
fn reference_sections() -> Result<Vec<(String, String)>, String> {
    let path = workspace_root().join(REFERENCE);
    let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(numbered_sections(&text))
}

/// The sections `wanted`, in that order: (number, markdown).
fn reference_parts(wanted: &[&str]) -> Result<Vec<(String, String)>, String> {
    let all = reference_sections()?;
    wanted
        .iter()
        .map(|w| {
            all.iter()
                .find(|(n, _)| n == w)
                .cloned()
                .ok_or_else(|| format!("{REFERENCE} has no section §{w}"))
        })
        .collect()
}

/// A section's title: its heading without the hashes and the number.
fn title(section: &str) -> String {
    let head = section.lines().next().unwrap_or("");
    let head = head.trim_start_matches('#').trim_start();
    head.trim_start_matches(|c: char| c.is_ascii_digit() || c == '.')
        .trim()
        .to_string()
}

/// `md` with every "§N" of a section that is not on the page (`on_page`) named by its
/// title instead: the FMU carries only its own sections, so a bare number would point
/// at nothing the reader has.
pub fn cite_absent(md: &str, on_page: &[&str], all: &[(String, String)]) -> String {
    let mut out = String::with_capacity(md.len());
    let mut rest = md;
    while let Some(i) = rest.find('§') {
        let (before, from) = rest.split_at(i);
        out.push_str(before);
        let after = &from['§'.len_utf8()..];
        let len = after
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(after.len());
        let number = after[..len].trim_end_matches('.');
        let known = all.iter().find(|(n, _)| n == number);
        match known {
            Some((_, body)) if !number.is_empty() && !on_page.contains(&number) => {
                // "the §9 check current" reads "the model reference's ... check current"
                let cap = out.ends_with("The ");
                if out.ends_with("the ") || cap {
                    out.truncate(out.len() - 4);
                }
                let the = if cap { "The" } else { "the" };
                out.push_str(&format!("{the} model reference's “{}”", title(body)));
                rest = &after[number.len()..];
            }
            _ => {
                out.push('§');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// A repository path in an inline code span (`sma-physics/src/wire.rs`): the FMU does not
/// carry the file, so the page says whose it is.
fn repository_path(code: &str) -> bool {
    code.contains('/')
        && !["documentation/", "dist/"]
            .iter()
            .any(|p| code.starts_with(p))
        && !code.contains("://")
        && workspace_root().join(code).exists()
}

/// What SmaWireActuator's section 8 leaves to the finger's sections: the joint it pairs
/// with (τ_l, J, c_θ) and how sigma_ref matches that joint's preload.
const PAIRING: &str = r#"## Pairing the actuator with a joint

The joint model you pair the actuator with integrates

    J·θ̈ = F_wire·r − τ_l − c_θ·θ̇ + τ_ext

and feeds back `x_tendon` = r·θ and `v_tendon` = r·θ̇, with r the wire's lever arm on the joint
(m), J the joint's inertia, c_θ its damping, τ_ext any external torque (a contact), and **τ_l the load
torque**: everything that opposes the wire at the angle θ. In SmaFingerPlant that is a preloaded
return spring and an added mass,

    τ_l = [ (F_l0 + k_s·r_l·sin θ)·r_l + m_L·g·L_m ]·cos θ

with F_l0 the spring's preload at θ = 0 (0.9 N), k_s its stiffness (200 N/m), r_l its lever arm
(10 mm), m_L a load mass at the arm L_m and g = 9.81 m/s²; J = J0 + m_L·L_m² (J0 the finger's own
inertia) and c_θ = c·r² (c a damper on the tendon). (The
plant's tendon is x = r·(θ + δ), where δ is its coupling offset: its slack input plus a pre-tension
offset. A joint without slack uses x = r·θ.)

**Matching the preload.** At `x_tendon` = 0, T = Ta and R = 1 (the cold wire, fully martensite) the
wire's stress is `sigma_ref`, so it pulls with F_wire = sigma_ref·A, A = π·d²/4. For the joint to rest
at x = 0, that force must balance the load torque there:

    sigma_ref = τ_l(0) / (A·r)

For the finger (no load mass) this is F_l0·r_l/(A·r) = 0.9 N · 0.01 m / (7.854e-9 m² · 0.015 m) =
76.394 MPa, the default. Set `sigma_ref` this way before initialization: with another value the
joint is out of balance at t = 0 and moves before any current flows. For a rest angle θ0 ≠ 0,
measure `x_tendon` from the rest pose, x = r·(θ − θ0), and use τ_l(θ0).
"#;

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
    // per open link: (dropped?, to a file of the repository?)
    let mut dropped_links = Vec::new();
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
                dropped_links.push((!keep, !keep && !dest_url.starts_with('#')));
                if keep {
                    out.push(e);
                }
            }
            Event::End(TagEnd::Link) => match dropped_links.pop().unwrap_or((false, false)) {
                (false, _) => out.push(e),
                // the page of the project that the link pointed to, by its name
                (true, true) => {
                    out.push(Event::Text(CowStr::from(" in the project's documentation")))
                }
                (true, false) => {}
            },
            Event::Code(ref c) if repository_path(c) => {
                let name = c.rsplit('/').next().unwrap_or(c).to_string();
                out.push(Event::Code(CowStr::from(name)));
                out.push(Event::Text(CowStr::from(" of the project's sources")));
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

/// The page's own part: the reference sections (a section cited but not on the page
/// named by its title), then the example with its figure.
pub fn body(model: &str, sections: &[&str], example: Option<&str>) -> Result<String, String> {
    let all = reference_sections()?;
    let parts = reference_parts(sections)?;
    // a top-level section brings its subsections
    let joined: String = parts.iter().map(|p| p.1.clone() + "\n").collect();
    let here: Vec<String> = numbered_sections(&joined)
        .into_iter()
        .map(|s| s.0)
        .collect();
    let here: Vec<&str> = here.iter().map(String::as_str).collect();
    let mut md = String::new();
    for (number, text) in parts {
        // the reader of an FMU has no checkout: say whose README it is
        let text = text.replace("The README's ", "The project README's ");
        md.push_str(&cite_absent(&text, &here, &all));
        md.push('\n');
        if model == "SmaWireActuator" && number == "8" {
            md.push_str(PAIRING);
            md.push('\n');
        }
    }
    let list: Vec<String> = sections.iter().map(|s| format!("§{s}")).collect();
    let mut html = format!(
        "<p>This page is {model}'s part of the project's model reference: its sections {}, numbered as \
         there, then an example. A section the text names by its title is one of the reference's other \
         sections, not on this page; a variable description below that cites \
         <code>{REFERENCE}</code> with a number means the section of that number here.</p>\n",
        list.join(", ")
    );
    html.push_str(&markdown_to_html(&md));
    if let Some(toml) = example {
        let fmpy = if toml.contains("In FMPy") || toml.contains("in FMPy") {
            " Comments in the file say how to do the same with FMPy."
        } else {
            ""
        };
        html.push_str(&format!(
            "<h2 id=\"example\">Example and expected response</h2>\n\
             <p>The figure is this FMU's response to the experiment file below (shown in full), computed \
             when the FMU was packaged by running it: <code>smafmu run</code> of the project on the file \
             (its <code>packaging/experiments/examples/{model}.toml</code>) gives the same figure and its \
             CSV.{fmpy}</p>\n\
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
            two.contains(
                "two file in the project's documentation <a href=\"https://example.org\">web</a>"
            ),
            "{two}"
        );
    }

    /// The text of a page without its tags (entities left as they are).
    fn text_of(html: &str) -> String {
        let mut out = String::new();
        let mut tag = false;
        for c in html.chars() {
            match c {
                '<' => tag = true,
                '>' => tag = false,
                c if !tag => out.push(c),
                _ => {}
            }
        }
        out
    }

    #[test]
    fn a_page_cites_only_its_own_sections_and_no_repository_file() {
        for (package, sections) in crate::package::FMUS {
            let model = if *package == "fmu-wire-actuator" {
                "SmaWireActuator"
            } else {
                package
            };
            let html = body(model, sections, None).unwrap();
            let text = text_of(&html);
            let md = reference_markdown(sections).unwrap();
            let here: Vec<String> = numbered_sections(&md).into_iter().map(|s| s.0).collect();
            for (i, _) in text.match_indices('§') {
                let after = &text[i + '§'.len_utf8()..];
                let n: String = after
                    .chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.')
                    .collect();
                let n = n.trim_end_matches('.');
                assert!(
                    here.iter().any(|h| h == n),
                    "{package}: §{n} is not on the page: {}",
                    &text[i.saturating_sub(80)..(i + 40).min(text.len())]
                );
            }
            // ... and a section that is on the page keeps its number
            for (n, sec) in numbered_sections(&md) {
                let named = format!("model reference's “{}”", title(&sec));
                assert!(!text.contains(&named), "{package}: §{n} is on the page");
            }
            let without_intro = text.replacen(REFERENCE, "", 1);
            for path in ["sma-physics/", "docs/", "tests/", "README.md", "src/"] {
                assert!(!without_intro.contains(path), "{package}: names {path}");
            }
            assert!(!text.contains("The README"), "{package}");
        }
    }

    #[test]
    fn the_actuator_page_defines_the_load_torque_and_the_preload() {
        let (_, sections) = crate::package::FMUS
            .iter()
            .find(|f| f.0 == "fmu-wire-actuator")
            .unwrap();
        let text = text_of(&body("SmaWireActuator", sections, None).unwrap());
        // §8 uses τ_l; the page now says what it is before and after
        let uses = text.find("F_wire·r − τ_l").unwrap();
        let defined = text.find("τ_l the load").unwrap();
        assert!(defined > uses, "{text}");
        assert!(text.contains("τ_l = [ (F_l0 + k_s·r_l·sin θ)·r_l + m_L·g·L_m ]·cos θ"));
        assert!(text.contains("sigma_ref = τ_l(0) / (A·r)"));
        assert!(text.contains("76.394 MPa, the default"));
    }

    #[test]
    fn an_absent_section_is_named_by_its_title() {
        let all = numbered_sections(MD);
        let md = "see §2 and §1.1; the §2 value. The §2 loop. Up to §3.";
        assert_eq!(
            cite_absent(md, &["1", "1.1"], &all),
            "see the model reference's “Second” and §1.1; the model reference's “Second” value. \
             The model reference's “Second” loop. Up to §3."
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
