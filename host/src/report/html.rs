//! The pieces of a report page: escaping, number cells, tables, embedded figures, and the page
//! frame with its style sheet (no network at view time: figures are `data:` URIs, the style and
//! the live page's script are inline).

use base64::Engine;
use std::fmt::Write;

/// Text made safe for HTML element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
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

/// A JSON value as a table cell: numbers to `digits` decimals, null as an en dash.
pub fn cell(v: &serde_json::Value, digits: usize) -> String {
    match v {
        serde_json::Value::Null => "–".into(),
        serde_json::Value::Number(n) if n.is_f64() => match n.as_f64() {
            Some(x) => format!("{x:.digits$}"),
            None => esc(&n.to_string()),
        },
        serde_json::Value::String(s) => esc(s),
        serde_json::Value::Array(xs) if xs.is_empty() => "none".into(),
        serde_json::Value::Array(xs) if xs.iter().all(|x| x.is_number()) => {
            let items: Vec<String> = xs.iter().map(|x| cell(x, digits)).collect();
            format!("[{}]", items.join(", "))
        }
        other => esc(&other.to_string()),
    }
}

/// A table with a header row; `rows` are already-escaped cells. `id` names it for the tests
/// and the live page.
pub fn table(id: &str, head: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = format!("<table id=\"{}\"><thead><tr>", esc(id));
    for h in head {
        let _ = write!(s, "<th>{}</th>", esc(h));
    }
    s.push_str("</tr></thead><tbody>\n");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{c}</td>");
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</tbody></table>\n");
    s
}

/// A figure from its SVG or PNG bytes, embedded as a `data:` URI in an `<img>` (a script in an
/// SVG does not run there, so a tampered run folder cannot run code in the page).
pub fn figure(name: &str, bytes: &[u8], caption: &str) -> String {
    let mime = if name.ends_with(".png") {
        "image/png"
    } else {
        "image/svg+xml"
    };
    let data = base64::engine::general_purpose::STANDARD.encode(bytes);
    format!(
        "<figure class=\"fig\" data-name=\"{}\"><img alt=\"{}\" src=\"data:{mime};base64,{data}\"><figcaption>{}</figcaption></figure>\n",
        esc(name),
        esc(caption),
        esc(caption)
    )
}

const STYLE: &str = "body{font:14px/1.45 system-ui,sans-serif;margin:1.5em auto;max-width:1200px;padding:0 1em;color:#222}\
h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.15em;margin-top:1.6em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:.5em 0}th,td{border:1px solid #ccc;padding:.15em .5em;text-align:right}\
th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}\
.fig{display:inline-block;margin:.5em;vertical-align:top}.fig img{max-width:560px;border:1px solid #ddd}\
figcaption{font-size:.85em;color:#555}pre{background:#f6f6f6;padding:.6em;overflow:auto}\
.meta{color:#555}#progress{background:#eef5ff;padding:.4em .6em;border-radius:4px}\
details{margin:.3em 0}summary{cursor:pointer}";

/// The page frame: `title`, the body, and `script` (empty for a static report).
pub fn page(title: &str, body: &str, script: &str) -> String {
    let script = if script.is_empty() {
        String::new()
    } else {
        format!("<script>{script}</script>")
    };
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width,initial-scale=1\">\
         <title>{}</title><style>{STYLE}</style></head>\n<body>\n{body}{script}</body></html>\n",
        esc(title)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_cannot_open_a_tag() {
        assert_eq!(
            esc("<script>\"x\" & 'y'</script>"),
            "&lt;script&gt;&quot;x&quot; &amp; &#39;y&#39;&lt;/script&gt;"
        );
    }

    #[test]
    fn cells_format_numbers_and_nulls() {
        let v: serde_json::Value = serde_json::json!([1.23456, null, 7, "a<b", [], [0.5, 3]]);
        let c: Vec<String> = v.as_array().unwrap().iter().map(|x| cell(x, 2)).collect();
        assert_eq!(c, ["1.23", "–", "7", "a&lt;b", "none", "[0.50, 3]"]);
    }

    #[test]
    fn a_figure_is_an_image_not_markup() {
        let f = figure("x.svg", b"<svg><script>alert(1)</script></svg>", "x");
        assert!(f.contains("src=\"data:image/svg+xml;base64,"), "{f}");
        assert!(!f.contains("<script>"), "{f}");
    }
}
