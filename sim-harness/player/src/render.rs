//! [`render_html`]: the page template from `assets/`, the runs injected as JSON.

use crate::run::PlayerRun;
use crate::wire::{PageRenderError, encode_page};

const TEMPLATE_HTML: &str = include_str!("../assets/player.html");
const STYLE_CSS: &str = include_str!("../assets/player.css");
const SCRIPT_JS: &str = include_str!("../assets/player.js");

/// One self-contained HTML page (no network: script, style and data inline) that replays
/// `runs` side by side on one clock: a canvas per run with the region, the sensors, the
/// true light, the light estimate, and every robot with its trail, Voronoi cell and target;
/// a time slider, play/pause, speed and left/right keys to step; one small chart per metric
/// name, a line per run, with a cursor at the current time (a click seeks).
///
/// `title` is shown as the page's title and heading (HTML-escaped). Opening the page with
/// `#t=2.5` starts it at 2.5 s; `#selftest` runs the page's self-test and writes its
/// findings as JSON into `<pre id="selftest-result">`.
///
/// # Errors
/// [`PageRenderError`] when a run's region has no area, its frames go back in time, a
/// coordinate is not finite or a robot id repeats within a frame.
///
/// # Examples
/// ```
/// use run_player::{Frame, PlayerRun, RobotFrame, render_html};
///
/// let run = PlayerRun {
///     label: "sync".into(),
///     region_m: [0.0, 0.0, 1.0, 1.0],
///     sensors_m: vec![[0.5, 0.5]],
///     frames: vec![Frame {
///         t_s: 0.0,
///         robots: vec![RobotFrame {
///             id: 0,
///             position_m: [0.25, 0.25],
///             // The unit square's centroid.
///             target_m: [0.5, 0.5],
///             cell_m: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
///         }],
///         light_m: [1.0, 1.0],
///         estimate_m: None,
///     }],
///     metrics: vec![],
/// };
/// let html = render_html("a </script> in a title", &[run])?;
/// assert!(html.starts_with("<!DOCTYPE html>"));
/// assert!(html.contains("a &lt;/script&gt; in a title"));
/// // 0.25 m on the 1e-5 m grid of a 1 m region.
/// assert!(html.contains(r#""p":[25000,25000]"#));
/// # Ok::<(), run_player::PageRenderError>(())
/// ```
pub fn render_html(title: &str, runs: &[PlayerRun]) -> Result<String, PageRenderError> {
    render_page(title, runs, &Notes::default())
}

/// What a page shows below the player: a text block (a run's summary) and links to the
/// files beside it (its records and plots). Both are HTML-escaped.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Notes {
    /// Preformatted text, e.g. the run's summary.
    pub text: String,
    /// `(label, relative href)` pairs.
    pub links: Vec<(String, String)>,
}

/// [`render_html`] with `notes` below the player.
///
/// # Errors
/// As [`render_html`].
pub fn render_page(title: &str, runs: &[PlayerRun], notes: &Notes) -> Result<String, PageRenderError> {
    let page = encode_page(runs)?;
    // Plain structs of numbers, strings and vectors: serialising them cannot fail.
    let json = serde_json::to_string(&page).expect("wire structs always serialise");
    let title = escape_html(title);
    let data = escape_script_json(&json);
    let mut notes_html = String::new();
    if !notes.text.is_empty() {
        notes_html += &format!("<pre>{}</pre>\n", escape_html(&notes.text));
    }
    if !notes.links.is_empty() {
        notes_html += "<ul>\n";
        for (label, href) in &notes.links {
            notes_html += &format!("<li><a href=\"{}\">{}</a></li>\n", escape_html(href), escape_html(label));
        }
        notes_html += "</ul>\n";
    }
    Ok(fill_template(
        TEMPLATE_HTML,
        &[
            ("{{TITLE}}", &title),
            ("{{STYLE}}", STYLE_CSS),
            ("{{SCRIPT}}", SCRIPT_JS),
            ("{{DATA}}", &data),
            ("{{NOTES}}", &notes_html),
        ],
    ))
}

/// Text safe inside an element or a quoted attribute.
fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// JSON safe inside `<script type="application/json">`: a script element ends only at
/// `</script`, and `<!--` changes how it is parsed, both need `<`. In JSON these characters
/// can only occur inside strings, where `\u003c` means the same.
fn escape_script_json(json: &str) -> String {
    let mut out = String::with_capacity(json.len());
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            c => out.push(c),
        }
    }
    out
}

/// `template` with each key replaced by its value in one pass: an inserted value is never
/// searched again, so a label that reads `{{DATA}}` stays a label.
fn fill_template(template: &str, fills: &[(&str, &str)]) -> String {
    let extra: usize = fills.iter().map(|(_, v)| v.len()).sum();
    let mut out = String::with_capacity(template.len() + extra);
    let mut rest = template;
    loop {
        let next = fills
            .iter()
            .filter_map(|(key, value)| rest.find(key).map(|at| (at, *key, *value)))
            .min_by_key(|(at, _, _)| *at);
        match next {
            Some((at, key, value)) => {
                out.push_str(&rest[..at]);
                out.push_str(value);
                rest = &rest[at + key.len()..];
            }
            None => {
                out.push_str(rest);
                return out;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_cannot_close_the_data_script() {
        let run = PlayerRun {
            label: "</script><script>alert(1)</script>".into(),
            region_m: [0.0, 0.0, 1.0, 1.0],
            sensors_m: vec![],
            frames: vec![],
            metrics: vec![],
        };
        let html = render_html("t", &[run]).expect("valid run");
        // The template's own script elements close, the label does not add any.
        let template_closes = TEMPLATE_HTML.matches("</script>").count();
        assert_eq!(html.matches("</script>").count(), template_closes);
        assert!(html.contains(r"\u003c/script\u003e\u003cscript\u003ealert(1)"));
    }

    #[test]
    fn the_assets_contain_no_closing_script_tag() {
        // The script and style are inlined into the template; either closing its element
        // early would break the page.
        assert!(!SCRIPT_JS.to_ascii_lowercase().contains("</script"));
        assert!(!STYLE_CSS.to_ascii_lowercase().contains("</style"));
    }

    #[test]
    fn template_keys_are_filled_once_and_values_are_not_rescanned() {
        let filled = fill_template(
            "<a>{{TITLE}}</a><b>{{DATA}}</b><c>{{TITLE}}</c>",
            &[("{{TITLE}}", "{{DATA}}"), ("{{DATA}}", "1")],
        );
        assert_eq!(filled, "<a>{{DATA}}</a><b>1</b><c>{{DATA}}</c>");
    }

    #[test]
    fn every_template_key_is_present() {
        for key in ["{{TITLE}}", "{{STYLE}}", "{{SCRIPT}}", "{{DATA}}"] {
            assert!(TEMPLATE_HTML.contains(key), "{key} missing from the template");
        }
    }

    #[test]
    fn html_special_characters_are_escaped() {
        assert_eq!(escape_html(r#"a<b>&"c'"#), "a&lt;b&gt;&amp;&quot;c&#39;");
    }
}
