//! `documentation/index.html`: the variable table and free-form sections.

use std::fmt::Write as _;

use crate::info::ModelInfo;
use crate::variable::{Start, VariableTable};
use crate::xml::{escape_xml, fmt_f64};

/// A caller-provided section of the documentation page. `body_html` is
/// inserted as is (the caller is responsible for it being valid HTML);
/// use [`DocSection::text`] to have plain text escaped into paragraphs.
#[derive(Debug, Clone, PartialEq)]
pub struct DocSection {
    pub title: String,
    pub body_html: String,
}

impl DocSection {
    /// A section from plain text: escaped, blank lines separate paragraphs.
    pub fn text(title: impl Into<String>, text: &str) -> Self {
        let mut body = String::new();
        for para in text.split("\n\n") {
            let p = para.trim();
            if !p.is_empty() {
                let _ = writeln!(body, "<p>{}</p>", html_escape(p));
            }
        }
        DocSection {
            title: title.into(),
            body_html: body,
        }
    }

    /// A section holding a `<pre>` block (e.g. a configuration file).
    pub fn preformatted(title: impl Into<String>, text: &str) -> Self {
        DocSection {
            title: title.into(),
            body_html: format!("<pre>{}</pre>\n", html_escape(text)),
        }
    }
}

/// HTML text escaping (newlines kept as is).
fn html_escape(s: &str) -> String {
    escape_xml(s).replace("&#10;", "\n").replace("&#9;", "\t")
}

fn opt(x: Option<f64>) -> String {
    x.map(fmt_f64).unwrap_or_default()
}

/// Writes a self-contained HTML page: model name and description, a table
/// of all variables (name, causality, variability, unit, start, min, max,
/// description) and the caller's sections, in order. Deterministic.
pub fn write_documentation_html(
    info: &ModelInfo,
    table: &VariableTable,
    extra_sections: &[DocSection],
) -> String {
    let mut o = String::new();
    let title = html_escape(&info.model_name);
    o.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    let _ = writeln!(o, "<title>{title}</title>");
    o.push_str(
        "<style>body{font-family:sans-serif;max-width:60em;margin:auto}\
table{border-collapse:collapse}td,th{border:1px solid #999;padding:2px 6px;text-align:left}\
pre{background:#f4f4f4;padding:0.5em;overflow:auto}</style>\n</head>\n<body>\n",
    );
    let _ = writeln!(o, "<h1>{title}</h1>");
    if !info.description.is_empty() {
        let _ = writeln!(o, "<p>{}</p>", html_escape(&info.description));
    }
    let _ = writeln!(
        o,
        "<p>FMI 2.0 co-simulation, model identifier <code>{}</code>.</p>",
        html_escape(&info.model_identifier)
    );
    o.push_str("<h2>Variables</h2>\n<table>\n<tr><th>Name</th><th>Value reference</th><th>Type</th><th>Causality</th><th>Variability</th><th>Unit</th><th>Start</th><th>Min</th><th>Max</th><th>Description</th></tr>\n");
    for v in table.iter() {
        let start = match &v.start {
            None => String::new(),
            Some(Start::Real(x)) => fmt_f64(*x),
            Some(Start::Integer(i)) => i.to_string(),
            Some(Start::Boolean(b)) => b.to_string(),
            Some(Start::String(s)) => format!("\"{s}\""),
        };
        let _ = writeln!(
            o,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            html_escape(&v.name),
            v.value_reference,
            v.scalar_type.xml_name(),
            v.causality.xml_name(),
            v.variability.xml_name(),
            html_escape(v.unit.as_deref().unwrap_or("")),
            html_escape(&start),
            opt(v.min),
            opt(v.max),
            html_escape(&v.description),
        );
    }
    o.push_str("</table>\n");
    for s in extra_sections {
        let _ = writeln!(o, "<h2>{}</h2>", html_escape(&s.title));
        o.push_str(&s.body_html);
        if !s.body_html.ends_with('\n') {
            o.push('\n');
        }
    }
    o.push_str("</body>\n</html>\n");
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variable::{Variability, Variable};

    #[test]
    fn lists_variables_and_sections() {
        let mut t = VariableTable::new();
        t.add(Variable::real_input("y<1>", 1, 0.5).with_unit("m"))
            .unwrap();
        t.add(Variable::real_parameter("gain", 2, Variability::Tunable, 2.0).with_max(10.0))
            .unwrap();
        let info = ModelInfo::new("M & N", "m");
        let h = write_documentation_html(
            &info,
            &t,
            &[
                DocSection::text("Settings", "a < b\n\nsecond"),
                DocSection::preformatted("config.toml", "x = \"<y>\"\n"),
            ],
        );
        assert!(h.contains("<title>M &amp; N</title>"));
        assert!(h.contains("<code>y&lt;1&gt;</code>"));
        assert!(h.contains("<td>tunable</td>"));
        assert!(h.contains("<td>10.0</td>"));
        assert!(h.contains("<p>a &lt; b</p>\n<p>second</p>"));
        assert!(h.contains("<pre>x = &quot;&lt;y&gt;&quot;\n</pre>"));
        assert_eq!(
            h,
            write_documentation_html(
                &info,
                &t,
                &[
                    DocSection::text("Settings", "a < b\n\nsecond"),
                    DocSection::preformatted("config.toml", "x = \"<y>\"\n"),
                ]
            )
        );
    }
}
